// gl_tf: the paper's pipeline. The state lives in GL buffer objects; each pass is a vertex shader
// run over GL_POINTS with the rasterizer discarded, whose outputs transform feedback captures into
// the other buffer set (shaders/tf_update.vert, shaders/physics.glsl). The layout follows the
// OpenGL SuperBible spring-mass sample: separate attributes, ping-pong buffer sets, a texture
// buffer over the input positions (and velocities) for the neighbour fetches.
#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "backends/gl_common/gl_util.hpp"
#include "backends/registry_entries.hpp"
#include "core/backend.hpp"

namespace sb {
namespace {

// A float4 per node: positions (xyz + mass slot) and velocities, or a stage state, or RK4's
// accumulators (x: the sum of the position derivatives, v: of the velocity derivatives).
struct StateBuffers {
  GLuint x = 0, v = 0;
};

constexpr size_t kFloat4 = 4 * sizeof(float);
constexpr size_t kConnectivityBytesPerNode = kNeighbourCount * sizeof(GLint);

// The pass kinds tf_update.vert is compiled for, with what each reads and writes.
struct PassKind {
  const char* name;     // for errors: "rk4 stage 2"
  const char* defines;  // selects the pass in tf_update.vert
  bool writes_accumulator;
};
const PassKind kExplicitEuler{"explicit_euler", "#define PASS_EXPLICIT_EULER\n", false};
const PassKind kSemiImplicitEuler{"semi_implicit_euler", "#define PASS_SEMI_IMPLICIT_EULER\n", false};
const PassKind kMidpointFrozen{"midpoint_frozen", "#define PASS_MIDPOINT_FROZEN\n", false};
const PassKind kRk4Frozen{"rk4_frozen", "#define PASS_RK4_FROZEN\n", false};
const PassKind kVerlet{"verlet", "#define PASS_VERLET\n", false};
const PassKind kMidpointStage1{"midpoint stage 1", "#define PASS_MIDPOINT_STAGE1\n", false};
const PassKind kMidpointStage2{"midpoint stage 2", "#define PASS_MIDPOINT_STAGE2\n", false};
const PassKind kRk4Stage[4] = {{"rk4 stage 1", "#define PASS_RK4_STAGE\n#define RK4_STAGE 1\n", true},
                               {"rk4 stage 2", "#define PASS_RK4_STAGE\n#define RK4_STAGE 2\n", true},
                               {"rk4 stage 3", "#define PASS_RK4_STAGE\n#define RK4_STAGE 3\n", true},
                               {"rk4 stage 4", "#define PASS_RK4_STAGE\n#define RK4_STAGE 4\n", false}};

// The GL 2+ functions gl_tf calls beyond gl_common's.
std::vector<NamedGlFunction> gl_tf_functions() {
  return {SB_GL_FUNCTION(glGenTransformFeedbacks), SB_GL_FUNCTION(glBindTransformFeedback),
          SB_GL_FUNCTION(glDeleteTransformFeedbacks), SB_GL_FUNCTION(glBindBufferBase),
          SB_GL_FUNCTION(glBeginTransformFeedback), SB_GL_FUNCTION(glEndTransformFeedback),
          SB_GL_FUNCTION(glTexBuffer), SB_GL_FUNCTION(glActiveTexture), SB_GL_FUNCTION(glUniform1f),
          SB_GL_FUNCTION(glUniform3f), SB_GL_FUNCTION(glUniform1i)};
}

// Everything gl_tf needs from the context, or the reason it cannot run.
Availability probe_gl_tf(const BackendOptions& options) {
  Availability a = GlContext::probe(options.gl_device);
  if (!a.available) return a;
  try {
    require_gl_functions("gl_tf", gl_tf_functions());
  } catch (const BackendError& e) {
    return {false, e.what()};
  }
  GLint separate = 0;
  glGetIntegerv(GL_MAX_TRANSFORM_FEEDBACK_SEPARATE_ATTRIBS, &separate);
  if (separate < 4)
    return {false, "GL_MAX_TRANSFORM_FEEDBACK_SEPARATE_ATTRIBS is " + std::to_string(separate) + ", RK4 needs 4"};
  return a;
}

class GlTfBackend final : public Backend {
 public:
  ~GlTfBackend() override { release(); }

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    size_t nodes = static_cast<size_t>(n) * n;
    size_t states = 4;  // two ping-pong sets of positions and velocities
    if (integrator == Integrator::Midpoint) states += 2;
    if (integrator == Integrator::Rk4) states += 8;  // two stage sets, two accumulator sets
    MemoryNeed need;
    need.device_bytes = nodes * (states * kFloat4 + kConnectivityBytesPerNode);
    // Host staging for the upload at init and for downloads.
    need.host_bytes = nodes * (2 * kFloat4 + kConnectivityBytesPerNode);
    return need;
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    context_ = &GlContext::acquire(options.gl_device);
    require_gl_functions("gl_tf", gl_tf_functions());
    setup_ = &setup;
    renderer_ = renderer;
    n_ = setup.n();
    nodes_ = setup.nodes();
    integrator_ = setup.integrator();
    check_limits();

    upload_initial_state();
    make_pass_framebuffer();
    build_passes();
    const ModelParams<float> first = setup.params<float>(0, 0);
    for (const Program& program : programs_) set_model_uniforms(program, first);
    check_gl("gl_tf init");

    // The timer: a GL_TIME_ELAPSED query if it reads the passes' time here (llvmpipe's reads 0).
    // Calibrated on one substep's passes, which write only buffers the first step overwrites.
    timer_choice_ = pick_timer([&] {
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, pass_framebuffer_);
      for (const Pass& pass : passes_[0]) run_pass(pass);
    });
    timer_ = std::make_unique<GlTimer>(timer_choice_.kind);
    check_gl("gl_tf's timer check");
    const IntegratorInfo& info = integrator_info(integrator_);
    bytes_per_substep_ = double(nodes_) * (info.bytes_per_node + double(info.passes) * kConnectivityBytesPerNode);
  }

  void step(long long frame) override {
    timer_->begin();
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, pass_framebuffer_);
    for (int sub = 0; sub < setup_->substeps(); ++sub) {
      const ModelParams<float> params = setup_->params<float>(frame, sub);
      for (const Program& program : programs_) set_drag_uniforms(program, params);
      for (const Pass& pass : passes_[current_]) {
        run_pass(pass);
        check_gl_pass(pass.kind->name);
      }
      current_ ^= 1;
    }
    times_.sim_ms = timer_->end_ms();
    times_.render_ms = 0;
    check_gl("gl_tf step of frame " + std::to_string(frame));
  }

  void render() override {
    if (!renderer_) return;
    times_.render_ms = renderer_->draw_gl_buffer(state_[current_].x, n_, static_cast<int>(kFloat4));
  }

  void download(HostState& out) override {
    std::vector<float> x(4 * nodes_), v(4 * nodes_);
    read_buffer(state_[current_].x, x);
    read_buffer(state_[current_].v, v);
    check_gl("gl_tf download");
    out.resize(n_);
    const ModelParams<double>& p = setup_->base_params();
    for (size_t i = 0; i < nodes_; ++i) {
      out.x[i] = dvec3{double(x[4 * i]), double(x[4 * i + 1]), double(x[4 * i + 2])};
      out.w[i] = double(x[4 * i + 3]);
      dvec3 vi{double(v[4 * i]), double(v[4 * i + 1]), double(v[4 * i + 2])};
      out.v[i] = integrator_ == Integrator::Verlet ? verlet_velocity(p, out.x[i], vi) : vi;
    }
  }

  FrameTimes last_frame_times() const override { return times_; }
  double bytes_per_substep() const override { return bytes_per_substep_; }

  std::map<std::string, std::string> run_attributes() const override {
    if (!context_) return {};
    std::map<std::string, std::string> a = context_->environment();
    const IntegratorInfo& info = integrator_info(integrator_);
    a["precision"] = "float32";
    a["layout"] =
        "float4 positions (xyz + mass slot, -1 pinned) and float4 velocities (x_prev for Verlet) in ping-pong "
        "buffer sets (GL_DYNAMIC_COPY), 12 neighbour indices per node in a connectivity texture buffer";
    a["variant"] = std::string("vertex shader + transform feedback, ") + std::to_string(info.passes) +
                   (info.passes > 1 ? " passes" : " pass") + " per substep" +
                   (info.approximation ? " (frozen neighbours: an approximation)" : "");
    a["timer"] = timer_choice_.describe();
    if (auto* gl_renderer = dynamic_cast<const GlRenderer*>(renderer_)) a["render_timer"] = gl_renderer->timer().describe();
    a["bytes_counted"] =
        "the integrator's float4 state traffic plus 48 bytes of connectivity per node and pass; neighbour "
        "fetches through the texture cache not counted";
    return a;
  }

 private:
  struct Program {
    GLuint id = 0;
    GLint drag_node = -1, drag_pos = -1, drag_vel = -1;
  };
  struct Pass {
    const PassKind* kind;
    GLuint program;
    GLuint update_vao;
    GLuint feedback;  // transform feedback object with the pass's output buffers bound
    GLuint neighbour_positions, neighbour_velocities;  // texture buffers over the forces' input state
  };

  void check_limits() const {
    GLint max_texels = 0;
    glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texels);
    if (3.0 * double(nodes_) > double(max_texels))
      throw BackendError("grid " + std::to_string(n_) + " needs " + std::to_string(3 * nodes_) +
                         " connectivity texels, more than GL_MAX_TEXTURE_BUFFER_SIZE " + std::to_string(max_texels));
    if (context_->has_extension("GL_NVX_gpu_memory_info")) {
      GLint free_kib = 0;
      glGetIntegerv(GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX, &free_kib);
      double need = double(memory_need(n_, integrator_).device_bytes);
      if (free_kib > 0 && need > 1024.0 * free_kib)
        throw BackendError("grid " + std::to_string(n_) + " needs " + format_bytes(need) + " of GPU memory, " +
                           format_bytes(1024.0 * free_kib) + " is free");
    }
  }

  GLuint new_buffer(size_t bytes, const void* data, GLenum usage) {
    GLuint b = 0;
    glGenBuffers(1, &b);
    buffers_.push_back(b);
    glBindBuffer(GL_ARRAY_BUFFER, b);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), data, usage);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    check_gl("allocating " + format_bytes(double(bytes)) + " for gl_tf");
    return b;
  }
  // State buffers are written by transform feedback and read by the GL: GL_DYNAMIC_COPY (the paper's).
  StateBuffers new_state(const std::vector<float>* x = nullptr, const std::vector<float>* v = nullptr) {
    return {new_buffer(nodes_ * kFloat4, x ? x->data() : nullptr, GL_DYNAMIC_COPY),
            new_buffer(nodes_ * kFloat4, v ? v->data() : nullptr, GL_DYNAMIC_COPY)};
  }

  GLuint texture_over(GLuint buffer, GLenum format) {
    auto it = textures_.find(buffer);
    if (it != textures_.end()) return it->second;
    GLuint t = 0;
    glGenTextures(1, &t);
    glBindTexture(GL_TEXTURE_BUFFER, t);
    glTexBuffer(GL_TEXTURE_BUFFER, format, buffer);
    glBindTexture(GL_TEXTURE_BUFFER, 0);
    textures_[buffer] = t;
    return t;
  }

  void upload_initial_state() {
    const HostState& s0 = setup_->initial_state();
    const bool verlet = integrator_ == Integrator::Verlet;
    std::vector<float> x(4 * nodes_), v(4 * nodes_);
    for (size_t i = 0; i < nodes_; ++i) {
      // Verlet keeps x_prev in the velocity slot, the mass slot in both (as the CPU backends do).
      dvec3 vi = verlet ? setup_->verlet_previous_positions()[i] : s0.v[i];
      const float px[4] = {float(s0.x[i].x), float(s0.x[i].y), float(s0.x[i].z), float(s0.w[i])};
      const float pv[4] = {float(vi.x), float(vi.y), float(vi.z), verlet ? float(s0.w[i]) : 0.0f};
      std::copy_n(px, 4, &x[4 * i]);
      std::copy_n(pv, 4, &v[4 * i]);
    }
    state_[0] = new_state(&x, &v);
    state_[1] = new_state();

    // Neighbour k of node (ix, iy) in physics.hpp's order, or -1 outside the grid.
    std::vector<GLint> connectivity(kNeighbourCount * nodes_);
    for (int iy = 0; iy < n_; ++iy)
      for (int ix = 0; ix < n_; ++ix)
        for (int k = 0; k < kNeighbourCount; ++k) {
          int dx, dy;
          neighbour_offset(k, dx, dy);
          int jx = ix + dx, jy = iy + dy;
          bool inside = jx >= 0 && jy >= 0 && jx < n_ && jy < n_;
          connectivity[(static_cast<size_t>(iy) * n_ + ix) * kNeighbourCount + k] = inside ? jy * n_ + jx : -1;
        }
    connectivity_ = new_buffer(connectivity.size() * sizeof(GLint), connectivity.data(), GL_STATIC_DRAW);
    connectivity_texture_ = texture_over(connectivity_, GL_RGBA32I);

    if (integrator_ == Integrator::Midpoint) stage_[0] = new_state();
    if (integrator_ == Integrator::Rk4) {
      stage_[0] = new_state();
      stage_[1] = new_state();
      accumulator_[0] = new_state();
      accumulator_[1] = new_state();
    }
  }

  GLuint program_for(const PassKind& kind) {
    auto it = program_of_kind_.find(&kind);
    if (it != program_of_kind_.end()) return programs_[it->second].id;
    std::vector<const char*> varyings = {"out_position", "out_velocity"};
    if (kind.writes_accumulator) {
      varyings.push_back("out_accumulator_x");
      varyings.push_back("out_accumulator_v");
    }
    Program p;
    p.id = link_program(std::string("tf_update.vert [") + kind.name + "]",
                        {compile_shader_files(GL_VERTEX_SHADER, {"physics.glsl", "tf_update.vert"}, kind.defines)},
                        varyings);
    programs_.push_back(p);
    program_of_kind_[&kind] = programs_.size() - 1;
    Program& q = programs_.back();
    glUseProgram(q.id);
    glUniform1i(uniform_location(q.id, "neighbour_positions"), 0);
    glUniform1i(uniform_location(q.id, "neighbour_velocities"), 1);
    glUniform1i(uniform_location(q.id, "connectivity"), 2);
    glUseProgram(0);
    q.drag_node = uniform_location(q.id, "p.drag_node");
    q.drag_pos = uniform_location(q.id, "p.drag_pos");
    q.drag_vel = uniform_location(q.id, "p.drag_vel");
    return q.id;
  }

  // An update VAO: the node's own state as separate attributes (0-1 the start-of-step state,
  // 2-3 a stage state, 4-5 the RK4 accumulators).
  GLuint update_vao(StateBuffers base, const StateBuffers* stage = nullptr, const StateBuffers* accumulator = nullptr) {
    auto key = std::make_tuple(base.x, stage ? stage->x : 0u, accumulator ? accumulator->x : 0u);
    auto it = vaos_.find(key);
    if (it != vaos_.end()) return it->second;
    GLuint vao = 0;
    glGenVertexArrays(1, &vao);
    glBindVertexArray(vao);
    auto attribute = [](GLuint location, GLuint buffer) {
      glBindBuffer(GL_ARRAY_BUFFER, buffer);
      glVertexAttribPointer(location, 4, GL_FLOAT, GL_FALSE, 0, nullptr);
      glEnableVertexAttribArray(location);
    };
    attribute(0, base.x);
    attribute(1, base.v);
    if (stage) {
      attribute(2, stage->x);
      attribute(3, stage->v);
    }
    if (accumulator) {
      attribute(4, accumulator->x);
      attribute(5, accumulator->v);
    }
    glBindVertexArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    vaos_[key] = vao;
    return vao;
  }

  // A transform feedback object with `outputs` bound to its binding points 0, 1, ...
  GLuint feedback(const std::vector<GLuint>& outputs) {
    GLuint f = 0;
    glGenTransformFeedbacks(1, &f);
    feedbacks_.push_back(f);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, f);
    for (size_t i = 0; i < outputs.size(); ++i)
      glBindBufferBase(GL_TRANSFORM_FEEDBACK_BUFFER, static_cast<GLuint>(i), outputs[i]);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, 0);
    return f;
  }

  Pass pass(const PassKind& kind, GLuint vao, const std::vector<GLuint>& outputs, StateBuffers forces_read) {
    return {&kind,
            program_for(kind),
            vao,
            feedback(outputs),
            texture_over(forces_read.x, GL_RGBA32F),
            texture_over(forces_read.v, GL_RGBA32F)};
  }

  // A surfaceless context has no default framebuffer, and a draw without a complete one fails
  // (GL_INVALID_FRAMEBUFFER_OPERATION) even with the rasterizer discarded: the passes draw into
  // this 1 x 1 one, which they never touch.
  void make_pass_framebuffer() {
    glGenRenderbuffers(1, &pass_renderbuffer_);
    glBindRenderbuffer(GL_RENDERBUFFER, pass_renderbuffer_);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, 1, 1);
    glBindRenderbuffer(GL_RENDERBUFFER, 0);
    glGenFramebuffers(1, &pass_framebuffer_);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, pass_framebuffer_);
    glFramebufferRenderbuffer(GL_DRAW_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, pass_renderbuffer_);
    GLenum status = glCheckFramebufferStatus(GL_DRAW_FRAMEBUFFER);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
    if (status != GL_FRAMEBUFFER_COMPLETE) throw BackendError("gl_tf's 1 x 1 framebuffer is incomplete");
  }

  // passes_[c]: one substep's passes when state_[c] holds the start-of-step state; the last pass
  // writes state_[1 - c].
  void build_passes() {
    for (int c = 0; c < 2; ++c) {
      const StateBuffers base = state_[c], next = state_[1 - c];
      std::vector<Pass>& out = passes_[c];
      const GLuint base_vao = update_vao(base);
      auto single = [&](const PassKind& kind) { out.push_back(pass(kind, base_vao, {next.x, next.v}, base)); };
      switch (integrator_) {
        case Integrator::ExplicitEuler: single(kExplicitEuler); break;
        case Integrator::SemiImplicitEuler: single(kSemiImplicitEuler); break;
        case Integrator::MidpointFrozen: single(kMidpointFrozen); break;
        case Integrator::Rk4Frozen: single(kRk4Frozen); break;
        case Integrator::Verlet: single(kVerlet); break;
        case Integrator::Midpoint: {
          const StateBuffers mid = stage_[0];
          out.push_back(pass(kMidpointStage1, base_vao, {mid.x, mid.v}, base));
          out.push_back(pass(kMidpointStage2, update_vao(base, &mid), {next.x, next.v}, mid));
          break;
        }
        case Integrator::Rk4: {
          // Stage states and accumulators ping-pong between sets A (0) and B (1): a buffer is
          // never read and captured in the same pass.
          const StateBuffers* s = stage_;
          const StateBuffers* acc = accumulator_;
          out.push_back(pass(kRk4Stage[0], base_vao, {s[0].x, s[0].v, acc[0].x, acc[0].v}, base));
          out.push_back(pass(kRk4Stage[1], update_vao(base, &s[0], &acc[0]), {s[1].x, s[1].v, acc[1].x, acc[1].v}, s[0]));
          out.push_back(pass(kRk4Stage[2], update_vao(base, &s[1], &acc[1]), {s[0].x, s[0].v, acc[0].x, acc[0].v}, s[1]));
          out.push_back(pass(kRk4Stage[3], update_vao(base, &s[0], &acc[0]), {next.x, next.v}, s[0]));
          break;
        }
      }
    }
  }

  // One pass: the paper's rasterizer-discarded points draw inside transform feedback.
  void run_pass(const Pass& pass) const {
    glUseProgram(pass.program);
    glBindVertexArray(pass.update_vao);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_BUFFER, pass.neighbour_positions);
    glActiveTexture(GL_TEXTURE1);
    glBindTexture(GL_TEXTURE_BUFFER, pass.neighbour_velocities);
    glActiveTexture(GL_TEXTURE2);
    glBindTexture(GL_TEXTURE_BUFFER, connectivity_texture_);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, pass.feedback);
    glEnable(GL_RASTERIZER_DISCARD);
    glBeginTransformFeedback(GL_POINTS);
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(nodes_));
    glEndTransformFeedback();
    glDisable(GL_RASTERIZER_DISCARD);
    glBindTransformFeedback(GL_TRANSFORM_FEEDBACK, 0);
    glBindVertexArray(0);
  }

  // The whole of ModelParams<float>, as physics.glsl's `uniform ModelParams p`.
  void set_model_uniforms(const Program& program, const ModelParams<float>& q) const {
    const GLuint id = program.id;
    glUseProgram(id);
    auto f1 = [&](const std::string& name, float value) { glUniform1f(uniform_location(id, name), value); };
    auto i1 = [&](const std::string& name, int value) { glUniform1i(uniform_location(id, name), value); };
    auto f3 = [&](const std::string& name, const vec3<float>& v) {
      glUniform3f(uniform_location(id, name), v.x, v.y, v.z);
    };
    i1("p.n", q.n);
    for (int k = 0; k < 3; ++k) {
      f1("p.ks[" + std::to_string(k) + "]", q.ks[k]);
      f1("p.kd[" + std::to_string(k) + "]", q.kd[k]);
    }
    for (int k = 0; k < kNeighbourCount; ++k) f1("p.rest[" + std::to_string(k) + "]", q.rest[k]);
    f3("p.gravity", q.gravity);
    f1("p.damping", q.damping);
    f1("p.h", q.h);
    f1("p.inv_h", q.inv_h);
    i1("p.ground_enabled", q.ground_enabled);
    f1("p.ground_y", q.ground_y);
    i1("p.sphere_enabled", q.sphere_enabled);
    f3("p.sphere_centre", q.sphere_centre);
    f1("p.sphere_radius", q.sphere_radius);
    set_drag_uniforms(program, q);
  }
  // What changes from substep to substep: the scripted drag.
  void set_drag_uniforms(const Program& program, const ModelParams<float>& q) const {
    glUseProgram(program.id);
    glUniform1i(program.drag_node, q.drag_node);
    glUniform3f(program.drag_pos, q.drag_pos.x, q.drag_pos.y, q.drag_pos.z);
    glUniform3f(program.drag_vel, q.drag_vel.x, q.drag_vel.y, q.drag_vel.z);
  }

  void read_buffer(GLuint buffer, std::vector<float>& out) const {
    glBindBuffer(GL_COPY_READ_BUFFER, buffer);
    glGetBufferSubData(GL_COPY_READ_BUFFER, 0, static_cast<GLsizeiptr>(out.size() * sizeof(float)), out.data());
    glBindBuffer(GL_COPY_READ_BUFFER, 0);
  }

  void release() {
    if (!context_) return;
    timer_.reset();
    for (GLuint f : feedbacks_) glDeleteTransformFeedbacks(1, &f);
    for (const auto& [key, vao] : vaos_) glDeleteVertexArrays(1, &vao);
    for (const auto& [buffer, texture] : textures_) glDeleteTextures(1, &texture);
    for (GLuint b : buffers_) glDeleteBuffers(1, &b);
    for (const Program& p : programs_) glDeleteProgram(p.id);
    if (pass_framebuffer_) glDeleteFramebuffers(1, &pass_framebuffer_);
    if (pass_renderbuffer_) glDeleteRenderbuffers(1, &pass_renderbuffer_);
    while (glGetError() != GL_NO_ERROR) {
      // nothing to report from a destructor
    }
  }

  GlContext* context_ = nullptr;
  const RunSetup* setup_ = nullptr;
  Renderer* renderer_ = nullptr;
  int n_ = 0;
  size_t nodes_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;

  StateBuffers state_[2];        // ping-pong: state_[current_] holds the current state
  StateBuffers stage_[2];        // midpoint's midpoint state (set 0); RK4's stage states
  StateBuffers accumulator_[2];  // RK4's weighted sums of the stages' derivatives
  GLuint connectivity_ = 0, connectivity_texture_ = 0;
  GLuint pass_framebuffer_ = 0, pass_renderbuffer_ = 0;
  int current_ = 0;

  std::vector<Program> programs_;
  std::map<const PassKind*, size_t> program_of_kind_;
  std::vector<Pass> passes_[2];
  std::map<std::tuple<GLuint, GLuint, GLuint>, GLuint> vaos_;
  std::map<GLuint, GLuint> textures_;  // buffer -> texture buffer over it
  std::vector<GLuint> buffers_, feedbacks_;

  TimerChoice timer_choice_;
  std::unique_ptr<GlTimer> timer_;
  FrameTimes times_;
  double bytes_per_substep_ = 0;
};

}  // namespace

BackendEntry gl_tf_entry() {
  BackendEntry e;
  e.name = "gl_tf";
  e.description = "GLSL vertex shader + transform feedback (the paper's pipeline)";
  e.in_default_sweep = true;
  e.probe = probe_gl_tf;
  e.create = [] { return std::unique_ptr<Backend>(new GlTfBackend()); };
  e.environment = [](const BackendOptions& o) { return GlContext::acquire(o.gl_device).environment(); };
  return e;
}

}  // namespace sb
