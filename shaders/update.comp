// gl_compute's update pass: one invocation per node, the node's state read from and written to
// shader storage buffers (std430, float4 per node: the same layout gl_tf's buffers have). The
// physics is physics.glsl's, the pass update_pass.glsl's (shared with gl_tf's tf_update.vert);
// this file only moves inputs and outputs. The host defines either WORKGROUP_SIZE, a group of
// that many consecutive nodes, dispatched as a 1-D or, for more groups than
// GL_MAX_COMPUTE_WORK_GROUP_COUNT[0] allows, a 2-D grid of groups numbered row by row; or
// WORKGROUP_TILE_X and WORKGROUP_TILE_Y, a group of a tile of the grid, dispatched over the grid in
// 2-D. The invocations outside the grid return.

#ifdef WORKGROUP_SIZE
layout(local_size_x = WORKGROUP_SIZE) in;
#else
layout(local_size_x = WORKGROUP_TILE_X, local_size_y = WORKGROUP_TILE_Y) in;
#endif

// Bindings 0-1: the start-of-step state; 2-3: the stage state (also what the forces read);
// 4-5: RK4's accumulators; 6-9: the outputs. Neighbour indices come from the node's grid position
// (fetch_connectivity below), not from a buffer: 48 bytes a node and pass less to read.
layout(std430, binding = 0) restrict readonly buffer InPosition { vec4 in_position[]; };
layout(std430, binding = 1) restrict readonly buffer InVelocity { vec4 in_velocity[]; };
#ifdef READS_STAGE_STATE
layout(std430, binding = 2) restrict readonly buffer InStagePosition { vec4 in_stage_position[]; };
layout(std430, binding = 3) restrict readonly buffer InStageVelocity { vec4 in_stage_velocity[]; };
#endif
#ifdef READS_ACCUMULATOR
layout(std430, binding = 4) restrict readonly buffer InAccumulatorX { vec4 in_accumulator_x[]; };
layout(std430, binding = 5) restrict readonly buffer InAccumulatorV { vec4 in_accumulator_v[]; };
#endif
layout(std430, binding = 6) restrict writeonly buffer OutPosition { vec4 out_position[]; };
layout(std430, binding = 7) restrict writeonly buffer OutVelocity { vec4 out_velocity[]; };
#ifdef WRITES_ACCUMULATOR
layout(std430, binding = 8) restrict writeonly buffer OutAccumulatorX { vec4 out_accumulator_x[]; };
layout(std430, binding = 9) restrict writeonly buffer OutAccumulatorV { vec4 out_accumulator_v[]; };
#endif
// physics.hpp's neighbour_offset, in its order: structural (+x, -x, +y, -y), shear, bend.
const ivec2 kNeighbourOffsets[12] = ivec2[](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1), ivec2(1, 1),
                                            ivec2(-1, -1), ivec2(1, -1), ivec2(-1, 1), ivec2(2, 0), ivec2(-2, 0),
                                            ivec2(0, 2), ivec2(0, -2));

// The grid position of the invocation's node, set once by main(): tiled groups have it from the
// dispatch, consecutive ones divide their index by n once.
ivec2 node_at;

// What gl_tf's connectivity buffer holds at texel 3 index + part: neighbours 4 part .. + 3 of node
// `index` (at node_at), each index or -1 outside the grid.
ivec4 fetch_connectivity(int index, int part) {
  ivec4 neighbours;
  for (int c = 0; c < 4; ++c) {
    ivec2 j = node_at + kNeighbourOffsets[4 * part + c];
    neighbours[c] = all(greaterThanEqual(j, ivec2(0))) && all(lessThan(j, ivec2(p.n))) ? j.y * p.n + j.x : -1;
  }
  return neighbours;
}

// The forces read the stage state in a stage pass, else the start-of-step state (as gl_tf's
// texture buffers do).
void fetch_neighbour(int j, out vec3 xj, out vec3 vj) {
#ifdef READS_STAGE_STATE
  xj = in_stage_position[j].xyz;
  vj = neighbour_velocity(xj, in_stage_velocity[j].xyz);
#else
  xj = in_position[j].xyz;
  vj = neighbour_velocity(xj, in_velocity[j].xyz);
#endif
}

void main() {
#ifdef WORKGROUP_SIZE
  uint group = gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x;
  int index = int(group * gl_WorkGroupSize.x + gl_LocalInvocationID.x);
  if (index >= p.n * p.n) return;
  node_at = ivec2(index % p.n, index / p.n);
#else
  node_at = ivec2(gl_GlobalInvocationID.xy);
  if (node_at.x >= p.n || node_at.y >= p.n) return;
  int index = node_at.y * p.n + node_at.x;
#endif
  PassInput s;
  s.position = in_position[index];
  s.velocity = in_velocity[index];
#ifdef READS_STAGE_STATE
  s.stage_position = in_stage_position[index];
  s.stage_velocity = in_stage_velocity[index];
#else
  s.stage_position = vec4(0.0);
  s.stage_velocity = vec4(0.0);
#endif
#ifdef READS_ACCUMULATOR
  s.accumulator_x = in_accumulator_x[index];
  s.accumulator_v = in_accumulator_v[index];
#else
  s.accumulator_x = vec4(0.0);
  s.accumulator_v = vec4(0.0);
#endif
  PassOutput o = update_node(index, s);
  out_position[index] = o.position;
  out_velocity[index] = o.velocity;
#ifdef WRITES_ACCUMULATOR
  out_accumulator_x[index] = o.accumulator_x;
  out_accumulator_v[index] = o.accumulator_v;
#endif
}
