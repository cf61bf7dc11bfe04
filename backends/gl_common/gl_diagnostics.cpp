#include "gl_diagnostics.hpp"

#include <algorithm>
#include <cstring>

#include "core/backend.hpp"
#include "gl_context.hpp"
#include "gl_util.hpp"

namespace sb {
namespace {

constexpr int kThreads = 256;  // shaders/diagnostics.comp's local_size_x
constexpr int kMaxGroups = 1024;

// shaders/diagnostics.comp's Params and Partial, std430.
struct Params {
  double ks[3];
  double rest[kNeighbourCount];
  double gravity[3];
  double inv_h;
  double centre[3];
  double distance;
  int n;
  int verlet;
  int groups;
};
struct Partial {
  double kinetic;
  double potential;
  double max_displacement;
  int unbounded_node;
  int pad;
};
static_assert(sizeof(Partial) == 32, "std430 layout of diagnostics.comp's Partial");

GLuint build(const char* defines, const char* name) {
  return link_program(name, {compile_shader_files(GL_COMPUTE_SHADER, {"diagnostics.comp"}, defines, "430 core")});
}

}  // namespace

std::string GlDiagnostics::support_problem(const GlContext& context) {
  if (context.major_version() > 4 || (context.major_version() == 4 && context.minor_version() >= 3)) return "";
  return "device diagnostics need OpenGL 4.3 (compute shaders), this context is " +
         std::to_string(context.major_version()) + "." + std::to_string(context.minor_version());
}

GlDiagnostics::GlDiagnostics(const RunSetup& setup, GLuint initial_positions) {
  require_gl_functions("the GL diagnostics", {SB_GL_FUNCTION(glDispatchCompute), SB_GL_FUNCTION(glMemoryBarrier),
                                              SB_GL_FUNCTION(glBindBufferBase), SB_GL_FUNCTION(glCopyBufferSubData)});
  blocks_program_ = build("", "diagnostics.comp");
  final_program_ = build("#define FINAL_PASS 1\n", "diagnostics.comp [final]");
  nodes_ = static_cast<long long>(setup.nodes());
  groups_ =
      static_cast<int>(std::min<long long>(std::max<long long>((nodes_ + kThreads - 1) / kThreads, 1), kMaxGroups));
  const ModelParams<double>& p = setup.base_params();
  Params params{};
  std::copy(p.ks, p.ks + 3, params.ks);
  std::copy(p.rest, p.rest + kNeighbourCount, params.rest);
  params.gravity[0] = p.gravity.x;
  params.gravity[1] = p.gravity.y;
  params.gravity[2] = p.gravity.z;
  params.inv_h = p.inv_h;
  const dvec3 c = setup.layout_centre();
  params.centre[0] = c.x;
  params.centre[1] = c.y;
  params.centre[2] = c.z;
  params.distance = setup.divergence_distance();
  params.n = setup.n();
  params.verlet = setup.integrator() == Integrator::Verlet ? 1 : 0;
  params.groups = groups_;
  params_ = pool_.make(sizeof params, &params, GL_STATIC_DRAW, "the GL diagnostics' parameters");
  partials_ = pool_.make(sizeof(Partial) * static_cast<size_t>(groups_ + 1), nullptr, GL_DYNAMIC_COPY,
                         "the GL diagnostics' partial sums");
  const size_t bytes = static_cast<size_t>(nodes_) * kFloat4;
  before_ = pool_.make(bytes, nullptr, GL_DYNAMIC_COPY, "the GL diagnostics' positions of the last check");
  glBindBuffer(GL_COPY_READ_BUFFER, initial_positions);
  glBindBuffer(GL_COPY_WRITE_BUFFER, before_);
  glCopyBufferSubData(GL_COPY_READ_BUFFER, GL_COPY_WRITE_BUFFER, 0, 0, static_cast<GLsizeiptr>(bytes));
  glBindBuffer(GL_COPY_READ_BUFFER, 0);
  glBindBuffer(GL_COPY_WRITE_BUFFER, 0);
  check_gl("the GL diagnostics' set-up");
}

GlDiagnostics::~GlDiagnostics() {
  if (blocks_program_) glDeleteProgram(blocks_program_);
  if (final_program_) glDeleteProgram(final_program_);
}

StateDiagnostics GlDiagnostics::run(StateBuffers state) {
  // The state's last writer may be a shader's stores (gl_compute) or transform feedback (gl_tf).
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, params_);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, partials_);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, state.x);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 3, state.v);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 4, before_);
  glUseProgram(blocks_program_);
  glDispatchCompute(static_cast<GLuint>(groups_), 1, 1);
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  glUseProgram(final_program_);
  glDispatchCompute(1, 1, 1);
  glMemoryBarrier(GL_BUFFER_UPDATE_BARRIER_BIT);
  Partial r{};
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, partials_);
  glGetBufferSubData(GL_SHADER_STORAGE_BUFFER, static_cast<GLintptr>(sizeof(Partial) * static_cast<size_t>(groups_)),
                     sizeof r, &r);
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  for (GLuint i = 0; i <= 4; ++i) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, i, 0);
  glUseProgram(0);
  check_gl("the GL diagnostics");
  return reduced_diagnostics(r.kinetic, r.potential, r.max_displacement, r.unbounded_node);
}

bool GlDiagnostics::run(const std::unique_ptr<GlDiagnostics>& d, StateBuffers state, StateDiagnostics& out) {
  if (!d) return false;
  out = d->run(state);
  return true;
}

std::string GlDiagnostics::description() {
  return "a GLSL compute reduction over the state's GL buffers after the frame (shaders/diagnostics.comp: each "
         "node's terms in double, 256-invocation groups adding their nodes and halving in shared memory, one group "
         "over the groups' partials); 32 bytes come back per check";
}

}  // namespace sb
