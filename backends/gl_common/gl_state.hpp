// What the GL backends (gl_tf, gl_compute) share about the grid's state: the buffer layout, the
// initial upload and the download, the passes of a substep (which buffers each reads and writes,
// which shader variant runs it) and the model uniforms of physics.glsl. The backends differ only in
// how a pass reads and writes those buffers (transform feedback or shader storage buffers).
#pragma once

#include <GL/glew.h>

#include <string>
#include <vector>

#include "core/model.hpp"

namespace sb {

class GlContext;

// A float4 per node: positions (xyz + mass slot, -1 pinned) and velocities (x_prev for Verlet),
// or a stage state, or RK4's accumulators (x: the sum of the position derivatives, v: of the
// velocity derivatives).
struct StateBuffers {
  GLuint x = 0, v = 0;
};

constexpr size_t kFloat4 = 4 * sizeof(float);
// 12 neighbour indices (GLint, -1 outside the grid) per node, in physics.hpp's order.
constexpr size_t kConnectivityBytesPerNode = kNeighbourCount * sizeof(GLint);

// A pass kind: the shader variant update_pass.glsl is compiled for.
struct PassKind {
  const char* name;     // for errors: "rk4 stage 2"
  const char* defines;  // selects the pass in update_pass.glsl
  bool writes_accumulator;
};

// Every buffer of one run. stage[0] holds midpoint's midpoint state; RK4 uses both stage sets and
// both accumulator sets (A and B ping-pong, so that no pass reads a buffer it writes).
struct GridBuffers {
  StateBuffers state[2];  // ping-pong: the current state, and the next
  StateBuffers stage[2];
  StateBuffers accumulator[2];
  GLuint connectivity = 0;
};

// One pass over the grid: what the node reads (base: the start-of-step state; stage: a stage
// state, which the forces read instead of base; accumulator) and the buffers it writes, in the
// order position, velocity[, accumulator x, accumulator v].
struct PassPlan {
  const PassKind* kind = nullptr;
  StateBuffers base;
  bool has_stage = false;
  StateBuffers stage;
  bool has_accumulator = false;
  StateBuffers accumulator;
  std::vector<GLuint> outputs;
  StateBuffers forces_read() const { return has_stage ? stage : base; }
};

// One substep's passes when buffers.state[current] holds the state at its start; the state after
// it is in buffers.state[end]. copy_only: gl_tf_passthrough's passes, as many as the integrator's
// (integrator_info().passes), each copying the position and velocity buffers into the other set
// unchanged (PASS_COPY) and reading nothing else.
struct SubstepPlan {
  std::vector<PassPlan> passes;
  int end = 0;
};
SubstepPlan plan_substep(Integrator integrator, const GridBuffers& buffers, int current, bool copy_only = false);

// How many float4 buffers a run of `integrator` allocates: 4 (two ping-pong sets), midpoint 6,
// RK4 12; copy_only runs allocate 4.
int float4_buffer_count(Integrator integrator, bool copy_only = false);

// Owns GL buffer objects; deletes them when released or destroyed (with the context current).
class GlBufferPool {
 public:
  GlBufferPool() = default;
  GlBufferPool(const GlBufferPool&) = delete;
  GlBufferPool& operator=(const GlBufferPool&) = delete;
  ~GlBufferPool() { release(); }
  // A buffer of `bytes` (with `data` when not null); throws BackendError naming `who` on a GL error.
  GLuint make(size_t bytes, const void* data, GLenum usage, const std::string& who);
  void release();

 private:
  std::vector<GLuint> buffers_;
};

// Allocates every buffer of a run and uploads the initial state: state[0] holds the set-up's
// initial positions (mass slot in w) and velocities (Verlet: x_prev, with the mass slot in w too,
// as the CPU backends keep it), state[1] and the stage and accumulator sets are uninitialised, the
// connectivity (only `with_connectivity`: gl_tf's texture buffer; gl_compute computes neighbour
// indices from the grid) holds physics.hpp's neighbour order. `usage` for the state buffers (the
// paper's GL_DYNAMIC_COPY); the connectivity is GL_STATIC_DRAW.
GridBuffers upload_grid(GlBufferPool& pool, const RunSetup& setup, GLenum usage, bool copy_only, bool with_connectivity,
                        const std::string& who);

// Reads a state set back into `out` (Verlet's velocity slot converted to (x - x_prev) / h).
// Callers that wrote the buffers from shaders issue the memory barrier first.
void download_state(const RunSetup& setup, StateBuffers state, HostState& out);

// The whole of ModelParams<float>, as physics.glsl's `uniform ModelParams p`, and the part that
// changes from substep to substep (the scripted drag). A uniform the program does not use is
// skipped (location -1).
struct ModelUniforms {
  GLuint program = 0;
  GLint drag_node = -1, drag_pos = -1, drag_vel = -1;
};
ModelUniforms model_uniforms(GLuint program);
void set_model_uniforms(const ModelUniforms& u, const ModelParams<float>& q);
void set_drag_uniforms(const ModelUniforms& u, const ModelParams<float>& q);

// Throws BackendError where the driver tells the free GPU memory (GL_NVX_gpu_memory_info) and
// `need_bytes` is more.
void check_free_gpu_memory(const GlContext& context, int n, double need_bytes);

}  // namespace sb
