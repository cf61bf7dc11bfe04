// gl_tf's update pass: one vertex per node, drawn as GL_POINTS with the rasterizer discarded; the
// new state is captured by transform feedback into the other buffer set (the paper's pipeline).
// The node's own state comes in as vertex attributes; its neighbours' state is fetched with
// texelFetch from texture buffers over the pass's input buffers, their indices from the
// connectivity texture buffer (physics.glsl).
//
// The host compiles one program per pass kind, defining exactly one of
//   PASS_EXPLICIT_EULER, PASS_SEMI_IMPLICIT_EULER, PASS_MIDPOINT_FROZEN, PASS_RK4_FROZEN,
//   PASS_VERLET, PASS_MIDPOINT_STAGE1, PASS_MIDPOINT_STAGE2, PASS_RK4_STAGE (with RK4_STAGE 1..4).

#ifdef PASS_MIDPOINT_STAGE2
#define READS_STAGE_STATE
#endif
#ifdef PASS_RK4_STAGE
#if RK4_STAGE > 1
#define READS_STAGE_STATE
#define READS_ACCUMULATOR
#endif
#if RK4_STAGE < 4
#define WRITES_ACCUMULATOR
#endif
#endif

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

// Captured in this order into separate buffers (GL_SEPARATE_ATTRIBS).
out vec4 out_position;
out vec4 out_velocity;
#ifdef WRITES_ACCUMULATOR
out vec4 out_accumulator_x;
out vec4 out_accumulator_v;
#endif

void fetch_neighbour(int j, out vec3 xj, out vec3 vj) {
  xj = texelFetch(neighbour_positions, j).xyz;
#ifdef PASS_VERLET
  vj = verlet_velocity(xj, texelFetch(neighbour_velocities, j).xyz);
#else
  vj = texelFetch(neighbour_velocities, j).xyz;
#endif
}

void main() {
  int index = gl_VertexID;
  vec3 x1, v1;                  // for Verlet, v1 is the new x_prev
  float velocity_slot_w = 0.0;  // Verlet keeps the mass slot in both buffers, as the CPU does
#if defined(PASS_EXPLICIT_EULER)
  explicit_euler_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
#elif defined(PASS_SEMI_IMPLICIT_EULER)
  semi_implicit_euler_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
#elif defined(PASS_MIDPOINT_FROZEN)
  midpoint_frozen_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
#elif defined(PASS_RK4_FROZEN)
  rk4_frozen_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
#elif defined(PASS_MIDPOINT_STAGE1)
  midpoint_stage1_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
#elif defined(PASS_MIDPOINT_STAGE2)
  midpoint_stage2_node(index, position.xyz, velocity.xyz, position.w, stage_position.xyz, stage_velocity.xyz, x1,
                       v1);
#elif defined(PASS_VERLET)
  verlet_node(index, position.xyz, velocity.xyz, position.w, x1, v1);
  velocity_slot_w = position.w;
#elif defined(PASS_RK4_STAGE)
#ifdef READS_STAGE_STATE
  vec3 xs = stage_position.xyz, vs = stage_velocity.xyz;
  vec3 acc_x_in = accumulator_x.xyz, acc_v_in = accumulator_v.xyz;
#else
  // Stage 1: the stage state is the start-of-step state, and the accumulator is only written.
  vec3 xs = position.xyz, vs = velocity.xyz;
  vec3 acc_x_in = vec3(0.0), acc_v_in = vec3(0.0);
#endif
  vec3 acc_x_out, acc_v_out;
  rk4_stage_node(RK4_STAGE, index, position.xyz, velocity.xyz, position.w, xs, vs, acc_x_in, acc_v_in, x1, v1,
                 acc_x_out, acc_v_out);
#ifdef WRITES_ACCUMULATOR
  out_accumulator_x = vec4(acc_x_out, 0.0);
  out_accumulator_v = vec4(acc_v_out, 0.0);
#endif
#else
#error tf_update.vert needs one PASS_ define
#endif
  out_position = vec4(x1, position.w);
  out_velocity = vec4(v1, velocity_slot_w);
}
