// gl_tf: the paper's pipeline. The state lives in GL buffer objects; each pass is a vertex shader
// run over GL_POINTS with the rasterizer discarded, whose outputs transform feedback captures into
// the other buffer set (shaders/tf_update.vert, with the physics of shaders/physics.glsl and the
// pass of shaders/update_pass.glsl, which gl_compute shares). The layout follows the OpenGL
// SuperBible spring-mass sample: separate attributes, ping-pong buffer sets, a texture buffer over
// the input positions (and velocities) for the neighbour fetches. The buffers and the passes of a
// substep are gl_common's (gl_state.hpp), shared with gl_compute.
//
// gl_tf_passthrough is the same backend with a copy-only shader (PASS_COPY): each pass copies the
// float4 positions and velocities through the same vertex-attribute fetch and transform-feedback
// capture, with no neighbour fetches and no physics, as many passes per substep as gl_tf runs for
// the integrator. Its time is what the hardware path itself costs; its state never changes.
#include "gl_tf_backend.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_diagnostics.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "backends/gl_common/gl_state.hpp"
#include "backends/gl_common/gl_util.hpp"
#include "core/backend.hpp"

namespace sb {
namespace {

// The GL 2+ functions gl_tf calls beyond gl_common's.
std::vector<NamedGlFunction> gl_tf_functions() {
  return {SB_GL_FUNCTION(glGenTransformFeedbacks),
          SB_GL_FUNCTION(glBindTransformFeedback),
          SB_GL_FUNCTION(glDeleteTransformFeedbacks),
          SB_GL_FUNCTION(glBindBufferBase),
          SB_GL_FUNCTION(glBeginTransformFeedback),
          SB_GL_FUNCTION(glEndTransformFeedback),
          SB_GL_FUNCTION(glTexBuffer),
          SB_GL_FUNCTION(glActiveTexture),
          SB_GL_FUNCTION(glUniform1f),
          SB_GL_FUNCTION(glUniform3f),
          SB_GL_FUNCTION(glUniform1i)};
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
  // passthrough: gl_tf_passthrough, the copy-only variant.
  explicit GlTfBackend(bool passthrough)
      : passthrough_(passthrough), name_(passthrough ? "gl_tf_passthrough" : "gl_tf") {}
  ~GlTfBackend() override { release(); }

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    size_t nodes = static_cast<size_t>(n) * n;
    MemoryNeed need;
    // The state buffers, the connectivity and the device diagnostics' positions of the last check.
    need.device_bytes =
        nodes * ((float4_buffer_count(integrator, passthrough_) + 1) * kFloat4 + kConnectivityBytesPerNode);
    // Host staging for the upload at init and for downloads.
    need.host_bytes = nodes * (2 * kFloat4 + kConnectivityBytesPerNode);
    return need;
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    context_ = &GlContext::acquire(options.gl_device);
    require_gl_functions(name_, gl_tf_functions());
    setup_ = &setup;
    renderer_ = renderer;
    n_ = setup.n();
    nodes_ = setup.nodes();
    integrator_ = setup.integrator();
    check_limits();

    // State buffers are written by transform feedback and read by the GL: GL_DYNAMIC_COPY (the paper's).
    buffers_ = upload_grid(pool_, setup, GL_DYNAMIC_COPY, passthrough_, true, name_);
    if (GlDiagnostics::support_problem(*context_).empty())
      diagnostics_ = std::make_unique<GlDiagnostics>(setup, buffers_.state[current_].x);
    connectivity_texture_ = texture_over(buffers_.connectivity, GL_RGBA32I);
    make_pass_framebuffer();
    build_passes();
    const ModelParams<float> first = setup.params<float>(0, 0);
    for (const ModelUniforms& program : programs_) set_model_uniforms(program, first);
    check_gl(name_ + " init");

    // The timer: a GL_TIME_ELAPSED query if it reads the passes' time here (llvmpipe's reads 0).
    // Calibrated on one substep's passes, which write only buffers the first step overwrites
    // (gl_tf_passthrough's copies write the current state's own values back).
    timer_choice_ = pick_timer([&] {
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, pass_framebuffer_);
      for (const Pass& pass : substeps_[0].passes) run_pass(pass);
    });
    timer_ = std::make_unique<GlTimer>(timer_choice_.kind);
    check_gl(name_ + "'s timer check");
    const IntegratorInfo& info = integrator_info(integrator_);
    // gl_tf_passthrough: per pass, the float4 position and velocity read and written (64 bytes).
    bytes_per_substep_ = passthrough_
                             ? double(nodes_) * info.passes * 4 * kFloat4
                             : double(nodes_) * (info.bytes_per_node + double(info.passes) * kConnectivityBytesPerNode);
  }

  void step(long long frame) override {
    timer_->begin();
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, pass_framebuffer_);
    for (int sub = 0; sub < setup_->substeps(); ++sub) {
      const ModelParams<float> params = setup_->params<float>(frame, sub);
      for (const ModelUniforms& program : programs_) set_drag_uniforms(program, params);
      const Substep& substep = substeps_[current_];
      for (const Pass& pass : substep.passes) {
        run_pass(pass);
        check_gl_pass(pass.kind->name);
      }
      current_ = substep.end;
    }
    times_.sim_ms = timer_->end_ms();
    times_.render_ms = 0;
    check_gl(name_ + " step of frame " + std::to_string(frame));
  }

  void render() override {
    if (!renderer_) return;
    times_.render_ms = renderer_->draw_gl_buffer(buffers_.state[current_].x, n_, static_cast<int>(kFloat4));
  }

  void download(HostState& out) override {
    download_state(*setup_, buffers_.state[current_], out);
    check_gl(name_ + " download");
  }

  bool device_diagnostics(StateDiagnostics& out) override {
    return GlDiagnostics::run(diagnostics_, buffers_.state[current_], out);
  }
  std::string device_diagnostics_description() const override {
    return diagnostics_ ? GlDiagnostics::description() : "";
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
    const std::string passes = std::to_string(info.passes) + (info.passes > 1 ? " passes" : " pass") + " per substep";
    if (passthrough_) {
      a["variant"] =
          "transform-feedback pass-through: a vertex shader that only copies the float4 position and "
          "velocity through transform feedback (no neighbour fetches, no physics), " +
          passes + " as gl_tf runs for this integrator; not a simulation";
      a["bytes_counted"] = "per node and pass, the float4 position and velocity read and written (64 bytes)";
    } else {
      a["variant"] = "vertex shader + transform feedback, " + passes +
                     (info.approximation ? " (frozen neighbours: an approximation)" : "");
      a["bytes_counted"] =
          "the integrator's float4 state traffic plus 48 bytes of connectivity per node and pass; neighbour "
          "fetches through the texture cache not counted";
    }
    a["timer"] = timer_choice_.describe();
    if (auto* gl_renderer = dynamic_cast<const GlRenderer*>(renderer_))
      a["render_timer"] = gl_renderer->timer().describe();
    return a;
  }

 private:
  struct Pass {
    const PassKind* kind;
    GLuint program;
    GLuint update_vao;
    GLuint feedback;                                   // transform feedback object with the pass's output buffers bound
    GLuint neighbour_positions, neighbour_velocities;  // texture buffers over the forces' input state
  };
  struct Substep {
    std::vector<Pass> passes;
    int end = 0;  // the state set the last pass writes
  };

  void check_limits() const {
    GLint max_texels = 0;
    glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &max_texels);
    if (3.0 * double(nodes_) > double(max_texels))
      throw BackendError("grid " + std::to_string(n_) + " needs " + std::to_string(3 * nodes_) +
                         " connectivity texels, more than GL_MAX_TEXTURE_BUFFER_SIZE " + std::to_string(max_texels));
    check_free_gpu_memory(*context_, n_, double(memory_need(n_, integrator_).device_bytes));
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

  GLuint program_for(const PassKind& kind) {
    auto it = program_of_kind_.find(&kind);
    if (it != program_of_kind_.end()) return programs_[it->second].program;
    std::vector<const char*> varyings = {"out_position", "out_velocity"};
    if (kind.writes_accumulator) {
      varyings.push_back("out_accumulator_x");
      varyings.push_back("out_accumulator_v");
    }
    GLuint id = link_program(
        std::string("tf_update.vert [") + kind.name + "]",
        {compile_shader_files(GL_VERTEX_SHADER, {"physics.glsl", "update_pass.glsl", "tf_update.vert"}, kind.defines)},
        varyings);
    programs_.push_back(model_uniforms(id));
    program_of_kind_[&kind] = programs_.size() - 1;
    glUseProgram(id);
    glUniform1i(uniform_location(id, "neighbour_positions"), 0);
    glUniform1i(uniform_location(id, "neighbour_velocities"), 1);
    glUniform1i(uniform_location(id, "connectivity"), 2);
    glUseProgram(0);
    return id;
  }

  // An update VAO: the node's own state as separate attributes (0-1 the start-of-step state,
  // 2-3 a stage state, 4-5 the RK4 accumulators).
  GLuint update_vao(const PassPlan& plan) {
    auto key = std::make_tuple(plan.base.x, plan.has_stage ? plan.stage.x : 0u,
                               plan.has_accumulator ? plan.accumulator.x : 0u);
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
    attribute(0, plan.base.x);
    attribute(1, plan.base.v);
    if (plan.has_stage) {
      attribute(2, plan.stage.x);
      attribute(3, plan.stage.v);
    }
    if (plan.has_accumulator) {
      attribute(4, plan.accumulator.x);
      attribute(5, plan.accumulator.v);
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
    if (status != GL_FRAMEBUFFER_COMPLETE) throw BackendError(name_ + "'s 1 x 1 framebuffer is incomplete");
  }

  // substeps_[c]: one substep's passes when state[c] holds the start-of-step state (gl_state.hpp's plan).
  void build_passes() {
    for (int c = 0; c < 2; ++c) {
      SubstepPlan plan = plan_substep(integrator_, buffers_, c, passthrough_);
      substeps_[c].end = plan.end;
      for (const PassPlan& p : plan.passes) {
        const StateBuffers forces = p.forces_read();
        substeps_[c].passes.push_back({p.kind, program_for(*p.kind), update_vao(p), feedback(p.outputs),
                                       texture_over(forces.x, GL_RGBA32F), texture_over(forces.v, GL_RGBA32F)});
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

  void release() {
    if (!context_) return;
    timer_.reset();
    diagnostics_.reset();
    for (GLuint f : feedbacks_) glDeleteTransformFeedbacks(1, &f);
    for (const auto& [key, vao] : vaos_) glDeleteVertexArrays(1, &vao);
    for (const auto& [buffer, texture] : textures_) glDeleteTextures(1, &texture);
    pool_.release();
    for (const ModelUniforms& p : programs_) glDeleteProgram(p.program);
    if (pass_framebuffer_) glDeleteFramebuffers(1, &pass_framebuffer_);
    if (pass_renderbuffer_) glDeleteRenderbuffers(1, &pass_renderbuffer_);
    while (glGetError() != GL_NO_ERROR) {
      // nothing to report from a destructor
    }
  }

  const bool passthrough_;
  const std::string name_;
  GlContext* context_ = nullptr;
  const RunSetup* setup_ = nullptr;
  std::unique_ptr<GlDiagnostics> diagnostics_;  // null where the context cannot run them
  Renderer* renderer_ = nullptr;
  int n_ = 0;
  size_t nodes_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;

  GlBufferPool pool_;
  GridBuffers buffers_;  // buffers_.state[current_] holds the current state
  GLuint connectivity_texture_ = 0;
  GLuint pass_framebuffer_ = 0, pass_renderbuffer_ = 0;
  int current_ = 0;

  std::vector<ModelUniforms> programs_;
  std::map<const PassKind*, size_t> program_of_kind_;
  Substep substeps_[2];
  std::map<std::tuple<GLuint, GLuint, GLuint>, GLuint> vaos_;
  std::map<GLuint, GLuint> textures_;  // buffer -> texture buffer over it
  std::vector<GLuint> feedbacks_;

  TimerChoice timer_choice_;
  std::unique_ptr<GlTimer> timer_;
  FrameTimes times_;
  double bytes_per_substep_ = 0;
};

}  // namespace

BackendEntry gl_tf_entry(BackendEntry e) {
  e.probe = probe_gl_tf;
  e.create = [] { return std::unique_ptr<Backend>(new GlTfBackend(false)); };
  e.environment = [](const BackendOptions& o) { return GlContext::acquire(o.gl_device).environment(); };
  e.reads_options = {"--gl-device"};
  return e;
}

// Not a simulation: the cost of gl_tf's passes when the shader only copies the state. Run it with
// --integrator explicit_euler for the report's pass-through column (one copy pass per substep).
BackendEntry gl_tf_passthrough_entry(BackendEntry e) {
  e.probe = probe_gl_tf;
  e.create = [] { return std::unique_ptr<Backend>(new GlTfBackend(true)); };
  e.environment = [](const BackendOptions& o) { return GlContext::acquire(o.gl_device).environment(); };
  e.reads_options = {"--gl-device"};
  return e;
}

}  // namespace sb
