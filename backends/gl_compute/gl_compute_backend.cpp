// gl_compute: the paper's all-GPU, no-CUDA pipeline through the GL stage that uses every
// multiprocessor. gl_tf's state layout (float4 positions with the mass slot and the -1 pin
// sentinel, float4 velocities or Verlet's x_prev, 12 neighbour indices per node, ping-pong sets,
// midpoint's and RK4's stage and accumulator sets: gl_common's gl_state.hpp, the same buffers and
// the same passes as gl_tf's) in shader storage buffers; one compute dispatch per pass
// (shaders/update.comp with the physics of shaders/physics.glsl and the pass of
// shaders/update_pass.glsl, the code gl_tf's vertex shader runs), a shader-storage memory barrier
// after each, so that a stage sees every neighbour's previous stage. The renderer draws straight
// from the position buffer (after the vertex-attribute barrier).
//
// One invocation per node. The work group is --workgroup: N consecutive nodes (default 256), or a
// WxH tile of the grid dispatched in 2-D, whose neighbour re-reads of the rows above and below hit
// the group's own multiprocessor's L1 rather than L2 (a row segment's neighbours above and below
// are other groups', on other multiprocessors). A variant that stages a tile plus halo in shared
// memory (like cuda_smem) is not built: cuda_smem measured slower than cuda_naive.
#include "gl_compute.hpp"

#include <algorithm>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_diagnostics.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "backends/gl_common/gl_state.hpp"
#include "backends/gl_common/gl_util.hpp"
#include "core/backend.hpp"
#include "core/environment.hpp"

namespace sb {

std::string gl_compute_support_problem(int major, int minor,
                                       const std::function<bool(const std::string&)>& has_extension) {
  if (major > 4 || (major == 4 && minor >= 3)) return "";
  std::string version = "OpenGL " + std::to_string(major) + "." + std::to_string(minor);
  std::string have;
  for (const char* e : {"GL_ARB_compute_shader", "GL_ARB_shader_storage_buffer_object"})
    have += std::string(have.empty() ? "" : ", ") + e + (has_extension(e) ? " present" : " absent");
  return "gl_compute needs OpenGL 4.3 (compute shaders and shader storage buffers, GLSL 4.30); this context is " +
         version + " (" + have + ")";
}

std::string gl_compute_workgroup_problem(const GlWorkgroup& g, const ComputeLimits& l) {
  const std::string name = "--workgroup " + g.text();
  if (g.x < 1 || g.y < 0) return name + " is not a work group";
  if (g.x > l.max_size_x)
    return name + (g.tiled() ? " is wider than" : " is larger than") +
           " GL_MAX_COMPUTE_WORK_GROUP_SIZE[0] = " + std::to_string(l.max_size_x);
  if (g.y > l.max_size_y)
    return name + " is taller than GL_MAX_COMPUTE_WORK_GROUP_SIZE[1] = " + std::to_string(l.max_size_y);
  if (g.invocations() > l.max_invocations)
    return name + " has more than GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS = " + std::to_string(l.max_invocations) +
           " invocations";
  return "";
}

namespace {

constexpr const char* kGlslVersion = "430 core";

// The GL 4.3 functions gl_compute calls beyond gl_common's.
std::vector<NamedGlFunction> gl_compute_functions() {
  return {SB_GL_FUNCTION(glDispatchCompute), SB_GL_FUNCTION(glMemoryBarrier), SB_GL_FUNCTION(glBindBufferBase),
          SB_GL_FUNCTION(glGetIntegeri_v),   SB_GL_FUNCTION(glUniform1f),     SB_GL_FUNCTION(glUniform3f),
          SB_GL_FUNCTION(glUniform1i),       SB_GL_FUNCTION(glGetInteger64v)};
}

// Throws BackendError with the reason gl_compute cannot run on this context with `options`.
void require_gl_compute(const GlContext& context, const BackendOptions& options) {
  std::string problem = gl_compute_support_problem(context.major_version(), context.minor_version(),
                                                   [&](const std::string& e) { return context.has_extension(e); });
  if (!problem.empty()) throw BackendError(problem);
  require_gl_functions("gl_compute", gl_compute_functions());
  ComputeLimits l = compute_limits();
  check_gl("reading the compute limits");
  problem = gl_compute_workgroup_problem(options.gl_workgroup, l);
  if (!problem.empty()) throw BackendError(problem);
}

Availability probe_gl_compute(const BackendOptions& options) {
  Availability a = GlContext::probe(options.gl_device);
  if (!a.available) return a;
  try {
    require_gl_compute(GlContext::acquire(options.gl_device), options);
  } catch (const BackendError& e) {
    return {false, e.what()};
  }
  return a;
}

class GlComputeBackend final : public Backend {
 public:
  ~GlComputeBackend() override { release(); }

  MemoryNeed memory_need(int n, Integrator integrator) const override {
    size_t nodes = static_cast<size_t>(n) * n;
    MemoryNeed need;
    // The state buffers and the device diagnostics' positions of the last check.
    need.device_bytes = nodes * (float4_buffer_count(integrator) + 1) * kFloat4;
    need.host_bytes = nodes * 2 * kFloat4;  // staging for upload and download
    return need;
  }

  void init(const RunSetup& setup, const BackendOptions& options, Renderer* renderer) override {
    context_ = &GlContext::acquire(options.gl_device);
    require_gl_compute(*context_, options);
    setup_ = &setup;
    renderer_ = renderer;
    n_ = setup.n();
    nodes_ = setup.nodes();
    integrator_ = setup.integrator();
    workgroup_ = options.gl_workgroup;
    const ComputeLimits limits = compute_limits();
    check_limits(limits);
    dispatch_ = gl_compute_dispatch_shape(n_, workgroup_, limits);
    if (!dispatch_.problem.empty()) throw BackendError(dispatch_.problem);

    // Written and read by the GL only: GL_DYNAMIC_COPY, as gl_tf's.
    buffers_ = upload_grid(pool_, setup, GL_DYNAMIC_COPY, false, false, "gl_compute");
    diagnostics_ = std::make_unique<GlDiagnostics>(setup, buffers_.state[current_].x);
    build_passes();
    const ModelParams<float> first = setup.params<float>(0, 0);
    for (const ModelUniforms& program : programs_) set_model_uniforms(program, first);
    check_gl("gl_compute init");

    // Calibrated on one substep's dispatches, which write only buffers the first step overwrites.
    timer_choice_ = pick_timer([&] {
      for (const Pass& pass : substeps_[0].passes) run_pass(pass);
    });
    timer_text_ = timer_choice_.describe();
    // llvmpipe runs a dispatch at the call and takes a query's start time only at its next flush
    // (here the first barrier) where a framebuffer is bound, as it is once the renderer exists: the
    // query then misses each frame's first dispatch (most of explicit Euler's frame), while the
    // calibration, many dispatches in one query, misses only one of them and
    // passes. A glFlush after glBeginQuery would fix the reading there but, on a GPU, would add the
    // host's command recording to the span; so the software device gets the host clock.
    if (timer_choice_.kind == GlTimerKind::TimeElapsedQuery && context_->device().software) {
      timer_choice_.kind = GlTimerKind::FinishAndHostClock;
      timer_text_ =
          "glFinish + host steady clock (on llvmpipe GL_TIME_ELAPSED misses each frame's first dispatch; "
          "its calibration read " +
          timer_text_ + ")";
    }
    timer_ = std::make_unique<GlTimer>(timer_choice_.kind);
    check_gl("gl_compute's timer check");
    const IntegratorInfo& info = integrator_info(integrator_);
    bytes_per_substep_ = double(nodes_) * info.bytes_per_node;
  }

  void step(long long frame) override {
    timer_->begin();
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
    check_gl("gl_compute step of frame " + std::to_string(frame));
  }

  void render() override {
    if (!renderer_) return;
    // The renderer fetches the positions as vertex attributes: shader stores must be visible to that.
    glMemoryBarrier(GL_VERTEX_ATTRIB_ARRAY_BARRIER_BIT);
    times_.render_ms = renderer_->draw_gl_buffer(buffers_.state[current_].x, n_, static_cast<int>(kFloat4));
  }

  void download(HostState& out) override {
    glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);  // glGetBufferSubData after shader stores
    download_state(*setup_, buffers_.state[current_], out);
    check_gl("gl_compute download");
  }

  // Every frame's last pass ends with a storage barrier, which the GL may carry out only at the next
  // dispatch: inside the next frame's timer. The check consumes that barrier with its own dispatches,
  // so it leaves one of its own behind, and the frame after a check waits on what every other frame
  // waits on.
  bool device_diagnostics(StateDiagnostics& out) override {
    const bool ran = GlDiagnostics::run(diagnostics_, buffers_.state[current_], out);
    if (ran) glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
    return ran;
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
        "shader storage buffer sets (std430, GL_DYNAMIC_COPY); neighbour indices computed from the node's grid "
        "position (no connectivity buffer)";
    a["variant"] = "compute shader over shader storage buffers, " + std::to_string(info.passes) +
                   (info.passes > 1 ? " dispatches" : " dispatch") +
                   " per substep with a shader-storage memory barrier after each" +
                   (info.approximation ? " (frozen neighbours: an approximation)" : "");
    a["workgroup"] = workgroup_.text();
    a["dispatch"] = std::to_string(dispatch_.x) + " x " + std::to_string(dispatch_.y) + " work groups of " +
                    (workgroup_.tiled() ? "a " + workgroup_.text() + " tile of the grid"
                                        : workgroup_.text() + " consecutive nodes") +
                    " (" + std::to_string(dispatch_.idle) + " invocations idle)";
    a["glsl_version"] = kGlslVersion;
    a["timer"] = timer_text_;
    if (auto* gl_renderer = dynamic_cast<const GlRenderer*>(renderer_))
      a["render_timer"] = gl_renderer->timer().describe();
    a["bytes_counted"] =
        "the integrator's float4 state traffic (every pass input read once and every output written once); "
        "neighbour fetches through the caches not counted";
    return a;
  }

 private:
  struct Binding {
    GLuint index, buffer;
  };
  struct Pass {
    const PassKind* kind;
    GLuint program;
    std::vector<Binding> bindings;  // update.comp's binding points
  };
  struct Substep {
    std::vector<Pass> passes;
    int end = 0;
  };

  void check_limits(const ComputeLimits& l) const {
    const double biggest = double(nodes_) * double(kFloat4);  // one state buffer
    if (biggest > double(l.max_block_bytes))
      throw BackendError("grid " + std::to_string(n_) + " needs a " + format_bytes(biggest) +
                         " shader storage block, more than GL_MAX_SHADER_STORAGE_BLOCK_SIZE " +
                         format_bytes(double(l.max_block_bytes)));
    check_free_gpu_memory(*context_, n_, double(memory_need(n_, integrator_).device_bytes));
  }

  GLuint program_for(const PassKind& kind) {
    auto it = program_of_kind_.find(&kind);
    if (it != program_of_kind_.end()) return programs_[it->second].program;
    const std::string shape = workgroup_.tiled()
                                  ? "#define WORKGROUP_TILE_X " + std::to_string(workgroup_.x) +
                                        "\n#define WORKGROUP_TILE_Y " + std::to_string(workgroup_.y) + "\n"
                                  : "#define WORKGROUP_SIZE " + std::to_string(workgroup_.x) + "\n";
    const std::string defines = std::string(kind.defines) + shape;
    GLuint id =
        link_program(std::string("update.comp [") + kind.name + "]",
                     {compile_shader_files(GL_COMPUTE_SHADER, {"physics.glsl", "update_pass.glsl", "update.comp"},
                                           defines, kGlslVersion)});
    programs_.push_back(model_uniforms(id));
    program_of_kind_[&kind] = programs_.size() - 1;
    return id;
  }

  // substeps_[c]: one substep's dispatches when state[c] holds the start-of-step state.
  void build_passes() {
    for (int c = 0; c < 2; ++c) {
      SubstepPlan plan = plan_substep(integrator_, buffers_, c);
      substeps_[c].end = plan.end;
      for (const PassPlan& p : plan.passes) {
        Pass pass{p.kind, program_for(*p.kind), {{0, p.base.x}, {1, p.base.v}}};
        if (p.has_stage) pass.bindings.insert(pass.bindings.end(), {{2, p.stage.x}, {3, p.stage.v}});
        if (p.has_accumulator) pass.bindings.insert(pass.bindings.end(), {{4, p.accumulator.x}, {5, p.accumulator.v}});
        for (size_t i = 0; i < p.outputs.size(); ++i) pass.bindings.push_back({GLuint(6 + i), p.outputs[i]});
        substeps_[c].passes.push_back(pass);
      }
    }
  }

  // One pass: a dispatch over every node, then the barrier that makes its stores visible to the
  // next pass's buffer reads.
  void run_pass(const Pass& pass) const {
    glUseProgram(pass.program);
    for (const Binding& b : pass.bindings) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, b.index, b.buffer);
    glDispatchCompute(static_cast<GLuint>(dispatch_.x), static_cast<GLuint>(dispatch_.y), 1);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }

  void release() {
    if (!context_) return;
    timer_.reset();
    diagnostics_.reset();
    for (GLuint i = 0; i <= 10; ++i) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, i, 0);
    pool_.release();
    for (const ModelUniforms& p : programs_) glDeleteProgram(p.program);
    while (glGetError() != GL_NO_ERROR) {
      // nothing to report from a destructor
    }
  }

  GlContext* context_ = nullptr;
  const RunSetup* setup_ = nullptr;
  std::unique_ptr<GlDiagnostics> diagnostics_;  // null where the context cannot run them
  Renderer* renderer_ = nullptr;
  int n_ = 0;
  size_t nodes_ = 0;
  Integrator integrator_ = Integrator::ExplicitEuler;
  GlWorkgroup workgroup_;
  DispatchShape dispatch_;

  GlBufferPool pool_;
  GridBuffers buffers_;  // buffers_.state[current_] holds the current state
  int current_ = 0;

  std::vector<ModelUniforms> programs_;
  std::map<const PassKind*, size_t> program_of_kind_;
  Substep substeps_[2];

  TimerChoice timer_choice_;
  std::string timer_text_;  // timer_choice_.describe(), or why the query was not used
  std::unique_ptr<GlTimer> timer_;
  FrameTimes times_;
  double bytes_per_substep_ = 0;
};

}  // namespace

BackendEntry gl_compute_entry(BackendEntry e) {
  e.probe = probe_gl_compute;
  e.create = [] { return std::unique_ptr<Backend>(new GlComputeBackend()); };
  e.environment = [](const BackendOptions& o) { return GlContext::acquire(o.gl_device).environment(); };
  e.reads_options = {"--gl-device", "--workgroup"};
  return e;
}

}  // namespace sb
