// gl_tf's update pass: one vertex per node, drawn as GL_POINTS with the rasterizer discarded; the
// new state is captured by transform feedback into the other buffer set (the paper's pipeline).
// The node's own state comes in as vertex attributes; its neighbours' state is fetched with
// texelFetch from texture buffers over the pass's input buffers, their indices from the
// connectivity texture buffer. The physics is physics.glsl's, the pass update_pass.glsl's
// (shared with gl_compute's update.comp); this file only moves inputs and outputs.

layout(location = 0) in vec4 position;  // xyz + the mass slot (mass, or -1 for a pinned node)
layout(location = 1) in vec4 velocity;  // for Verlet: x_prev (and the mass slot)
#ifdef READS_STAGE_STATE
layout(location = 2) in vec4 stage_position;
layout(location = 3) in vec4 stage_velocity;
#endif
#ifdef READS_ACCUMULATOR
layout(location = 4) in vec4 accumulator_x;
layout(location = 5) in vec4 accumulator_v;
#endif

// Texture buffers over the state this pass's forces read: the start-of-step state, or the
// previous stage's output.
uniform samplerBuffer neighbour_positions;
uniform samplerBuffer neighbour_velocities;
uniform isamplerBuffer connectivity;

// Captured in this order into separate buffers (GL_SEPARATE_ATTRIBS).
out vec4 out_position;
out vec4 out_velocity;
#ifdef WRITES_ACCUMULATOR
out vec4 out_accumulator_x;
out vec4 out_accumulator_v;
#endif

ivec4 fetch_connectivity(int index, int part) { return texelFetch(connectivity, 3 * index + part); }

void fetch_neighbour(int j, out vec3 xj, out vec3 vj) {
  xj = texelFetch(neighbour_positions, j).xyz;
  vj = neighbour_velocity(xj, texelFetch(neighbour_velocities, j).xyz);
}

void main() {
  PassInput s;
  s.position = position;
  s.velocity = velocity;
#ifdef READS_STAGE_STATE
  s.stage_position = stage_position;
  s.stage_velocity = stage_velocity;
#else
  s.stage_position = vec4(0.0);
  s.stage_velocity = vec4(0.0);
#endif
#ifdef READS_ACCUMULATOR
  s.accumulator_x = accumulator_x;
  s.accumulator_v = accumulator_v;
#else
  s.accumulator_x = vec4(0.0);
  s.accumulator_v = vec4(0.0);
#endif
  PassOutput o = update_node(gl_VertexID, s);
  out_position = o.position;
  out_velocity = o.velocity;
#ifdef WRITES_ACCUMULATOR
  out_accumulator_x = o.accumulator_x;
  out_accumulator_v = o.accumulator_v;
#endif
}
