#include "gl_state.hpp"

#include <algorithm>

#include "core/backend.hpp"
#include "core/environment.hpp"
#include "gl_context.hpp"
#include "gl_util.hpp"

namespace sb {

namespace {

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
const PassKind kCopy{"copy", "#define PASS_COPY\n", false};

}  // namespace

SubstepPlan plan_substep(Integrator integrator, const GridBuffers& b, int current, bool copy_only) {
  SubstepPlan plan;
  auto add = [&](const PassKind& kind, StateBuffers base, const StateBuffers* stage, const StateBuffers* acc,
                 std::vector<GLuint> outputs) {
    PassPlan p;
    p.kind = &kind;
    p.base = base;
    if (stage) p.has_stage = true, p.stage = *stage;
    if (acc) p.has_accumulator = true, p.accumulator = *acc;
    p.outputs = std::move(outputs);
    plan.passes.push_back(p);
  };
  if (copy_only) {
    const int passes = integrator_info(integrator).passes;
    int set = current;
    for (int i = 0; i < passes; ++i, set ^= 1)
      add(kCopy, b.state[set], nullptr, nullptr, {b.state[set ^ 1].x, b.state[set ^ 1].v});
    plan.end = set;
    return plan;
  }
  const StateBuffers base = b.state[current], next = b.state[1 - current];
  plan.end = 1 - current;
  auto single = [&](const PassKind& kind) { add(kind, base, nullptr, nullptr, {next.x, next.v}); };
  switch (integrator) {
    case Integrator::ExplicitEuler: single(kExplicitEuler); break;
    case Integrator::SemiImplicitEuler: single(kSemiImplicitEuler); break;
    case Integrator::MidpointFrozen: single(kMidpointFrozen); break;
    case Integrator::Rk4Frozen: single(kRk4Frozen); break;
    case Integrator::Verlet: single(kVerlet); break;
    case Integrator::Midpoint: {
      const StateBuffers& mid = b.stage[0];
      add(kMidpointStage1, base, nullptr, nullptr, {mid.x, mid.v});
      add(kMidpointStage2, base, &mid, nullptr, {next.x, next.v});
      break;
    }
    case Integrator::Rk4: {
      // Stage states and accumulators ping-pong between sets A (0) and B (1): a buffer is never
      // read and written in the same pass.
      const StateBuffers* s = b.stage;
      const StateBuffers* acc = b.accumulator;
      add(kRk4Stage[0], base, nullptr, nullptr, {s[0].x, s[0].v, acc[0].x, acc[0].v});
      add(kRk4Stage[1], base, &s[0], &acc[0], {s[1].x, s[1].v, acc[1].x, acc[1].v});
      add(kRk4Stage[2], base, &s[1], &acc[1], {s[0].x, s[0].v, acc[0].x, acc[0].v});
      add(kRk4Stage[3], base, &s[0], &acc[0], {next.x, next.v});
      break;
    }
  }
  return plan;
}

int float4_buffer_count(Integrator integrator, bool copy_only) {
  int buffers = 4;  // two ping-pong sets of positions and velocities
  if (copy_only) return buffers;
  if (integrator == Integrator::Midpoint) buffers += 2;
  if (integrator == Integrator::Rk4) buffers += 8;  // two stage sets, two accumulator sets
  return buffers;
}

GLuint GlBufferPool::make(size_t bytes, const void* data, GLenum usage, const std::string& who) {
  GLuint b = 0;
  glGenBuffers(1, &b);
  buffers_.push_back(b);
  glBindBuffer(GL_ARRAY_BUFFER, b);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), data, usage);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  check_gl("allocating " + format_bytes(double(bytes)) + " for " + who);
  return b;
}

void GlBufferPool::release() {
  for (GLuint b : buffers_) glDeleteBuffers(1, &b);
  buffers_.clear();
}

// Neighbour k of node (ix, iy) in physics.hpp's order, or -1 outside the grid.
GLuint upload_connectivity(GlBufferPool& pool, int n, const std::string& who) {
  const size_t nodes = static_cast<size_t>(n) * static_cast<size_t>(n);
  std::vector<GLint> connectivity(kNeighbourCount * nodes);
  for (int iy = 0; iy < n; ++iy)
    for (int ix = 0; ix < n; ++ix)
      for (int k = 0; k < kNeighbourCount; ++k) {
        int dx, dy;
        neighbour_offset(k, dx, dy);
        int jx = ix + dx, jy = iy + dy;
        bool inside = jx >= 0 && jy >= 0 && jx < n && jy < n;
        connectivity[(static_cast<size_t>(iy) * n + ix) * kNeighbourCount + k] = inside ? jy * n + jx : -1;
      }
  return pool.make(connectivity.size() * sizeof(GLint), connectivity.data(), GL_STATIC_DRAW, who);
}

GridBuffers upload_grid(GlBufferPool& pool, const RunSetup& setup, GLenum usage, bool copy_only, bool with_connectivity,
                        const std::string& who) {
  const size_t nodes = setup.nodes();
  const int n = setup.n();
  const Integrator integrator = setup.integrator();
  const HostState& s0 = setup.initial_state();
  const bool verlet = integrator == Integrator::Verlet;
  std::vector<float> x(4 * nodes), v(4 * nodes);
  for (size_t i = 0; i < nodes; ++i) {
    // Verlet keeps x_prev in the velocity slot, the mass slot in both (as the CPU backends do).
    dvec3 vi = verlet ? setup.verlet_previous_positions()[i] : s0.v[i];
    const float px[4] = {float(s0.x[i].x), float(s0.x[i].y), float(s0.x[i].z), float(s0.w[i])};
    const float pv[4] = {float(vi.x), float(vi.y), float(vi.z), verlet ? float(s0.w[i]) : 0.0f};
    std::copy_n(px, 4, &x[4 * i]);
    std::copy_n(pv, 4, &v[4 * i]);
  }
  auto state = [&](const std::vector<float>* px, const std::vector<float>* pv) {
    return StateBuffers{pool.make(nodes * kFloat4, px ? px->data() : nullptr, usage, who),
                        pool.make(nodes * kFloat4, pv ? pv->data() : nullptr, usage, who)};
  };
  GridBuffers b;
  b.state[0] = state(&x, &v);
  b.state[1] = state(nullptr, nullptr);

  if (with_connectivity) b.connectivity = upload_connectivity(pool, n, who);

  if (!copy_only && integrator == Integrator::Midpoint) b.stage[0] = state(nullptr, nullptr);
  if (!copy_only && integrator == Integrator::Rk4) {
    b.stage[0] = state(nullptr, nullptr);
    b.stage[1] = state(nullptr, nullptr);
    b.accumulator[0] = state(nullptr, nullptr);
    b.accumulator[1] = state(nullptr, nullptr);
  }
  return b;
}

void download_state(const RunSetup& setup, StateBuffers state, HostState& out) {
  const size_t nodes = setup.nodes();
  std::vector<float> x(4 * nodes), v(4 * nodes);
  auto read = [](GLuint buffer, std::vector<float>& to) {
    glBindBuffer(GL_COPY_READ_BUFFER, buffer);
    glGetBufferSubData(GL_COPY_READ_BUFFER, 0, static_cast<GLsizeiptr>(to.size() * sizeof(float)), to.data());
    glBindBuffer(GL_COPY_READ_BUFFER, 0);
  };
  read(state.x, x);
  read(state.v, v);
  out.resize(setup.n());
  const bool verlet = setup.integrator() == Integrator::Verlet;
  const ModelParams<double>& p = setup.base_params();
  for (size_t i = 0; i < nodes; ++i) {
    out.x[i] = dvec3{double(x[4 * i]), double(x[4 * i + 1]), double(x[4 * i + 2])};
    out.w[i] = double(x[4 * i + 3]);
    dvec3 vi{double(v[4 * i]), double(v[4 * i + 1]), double(v[4 * i + 2])};
    out.v[i] = verlet ? verlet_velocity(p, out.x[i], vi) : vi;
  }
}

ModelUniforms model_uniforms(GLuint program) {
  ModelUniforms u;
  u.program = program;
  u.drag_node = uniform_location(program, "p.drag_node");
  u.drag_pos = uniform_location(program, "p.drag_pos");
  u.drag_vel = uniform_location(program, "p.drag_vel");
  return u;
}

void set_model_uniforms(const ModelUniforms& u, const ModelParams<float>& q) {
  const GLuint id = u.program;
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
  set_drag_uniforms(u, q);
}

void set_drag_uniforms(const ModelUniforms& u, const ModelParams<float>& q) {
  glUseProgram(u.program);
  glUniform1i(u.drag_node, q.drag_node);
  glUniform3f(u.drag_pos, q.drag_pos.x, q.drag_pos.y, q.drag_pos.z);
  glUniform3f(u.drag_vel, q.drag_vel.x, q.drag_vel.y, q.drag_vel.z);
}

void check_free_gpu_memory(const GlContext& context, int n, double need_bytes) {
  if (!context.has_extension("GL_NVX_gpu_memory_info")) return;
  GLint free_kib = 0;
  glGetIntegerv(GL_GPU_MEMORY_INFO_CURRENT_AVAILABLE_VIDMEM_NVX, &free_kib);
  if (free_kib > 0 && need_bytes > 1024.0 * free_kib)
    throw BackendError("grid " + std::to_string(n) + " needs " + format_bytes(need_bytes) + " of GPU memory, " +
                       format_bytes(1024.0 * free_kib) + " is free");
}

}  // namespace sb
