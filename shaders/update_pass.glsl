// One update pass for one node, shared by gl_tf (tf_update.vert: a vertex per node, the outputs
// captured by transform feedback) and gl_compute (update.comp: an invocation per node, the
// outputs stored into shader storage buffers). Those entry points only move the node's inputs and
// outputs; which integrator function runs, and on what, is decided here, once.
//
// The host compiles one program per pass kind, defining exactly one of
//   PASS_EXPLICIT_EULER, PASS_SEMI_IMPLICIT_EULER, PASS_MIDPOINT_FROZEN, PASS_RK4_FROZEN,
//   PASS_VERLET, PASS_MIDPOINT_STAGE1, PASS_MIDPOINT_STAGE2, PASS_RK4_STAGE (with RK4_STAGE 1..4),
//   PASS_COPY (gl_tf_passthrough: the state copied unchanged, no physics).
// Included after physics.glsl and before the entry point, which reads the READS_ and WRITES_
// macros below to declare its inputs and outputs.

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

// A node's inputs: the start-of-step state (position: xyz + the mass slot, mass or -1 for a
// pinned node; velocity: for Verlet, x_prev and the mass slot), the stage state a stage pass reads
// (READS_STAGE_STATE) and RK4's accumulators (READS_ACCUMULATOR). Unread members are zero.
struct PassInput {
  vec4 position;
  vec4 velocity;
  vec4 stage_position;
  vec4 stage_velocity;
  vec4 accumulator_x;
  vec4 accumulator_v;
};
// What the pass writes for the node (the accumulators only with WRITES_ACCUMULATOR).
struct PassOutput {
  vec4 position;
  vec4 velocity;
  vec4 accumulator_x;
  vec4 accumulator_v;
};

// A neighbour's velocity from its velocity slot, for fetch_neighbour: Verlet's slot holds x_prev.
vec3 neighbour_velocity(vec3 xj, vec3 velocity_slot) {
#ifdef PASS_VERLET
  return verlet_velocity(xj, velocity_slot);
#else
  return velocity_slot;
#endif
}

PassOutput update_node(int index, PassInput s) {
  PassOutput o;
  o.accumulator_x = vec4(0.0);
  o.accumulator_v = vec4(0.0);
#ifdef PASS_COPY
  o.position = s.position;
  o.velocity = s.velocity;
#else
  vec3 x1, v1;                  // for Verlet, v1 is the new x_prev
  float velocity_slot_w = 0.0;  // Verlet keeps the mass slot in both buffers, as the CPU does
#if defined(PASS_EXPLICIT_EULER)
  explicit_euler_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
#elif defined(PASS_SEMI_IMPLICIT_EULER)
  semi_implicit_euler_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
#elif defined(PASS_MIDPOINT_FROZEN)
  midpoint_frozen_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
#elif defined(PASS_RK4_FROZEN)
  rk4_frozen_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
#elif defined(PASS_MIDPOINT_STAGE1)
  midpoint_stage1_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
#elif defined(PASS_MIDPOINT_STAGE2)
  midpoint_stage2_node(index, s.position.xyz, s.velocity.xyz, s.position.w, s.stage_position.xyz,
                       s.stage_velocity.xyz, x1, v1);
#elif defined(PASS_VERLET)
  verlet_node(index, s.position.xyz, s.velocity.xyz, s.position.w, x1, v1);
  velocity_slot_w = s.position.w;
#elif defined(PASS_RK4_STAGE)
#ifdef READS_STAGE_STATE
  vec3 xs = s.stage_position.xyz, vs = s.stage_velocity.xyz;
  vec3 acc_x_in = s.accumulator_x.xyz, acc_v_in = s.accumulator_v.xyz;
#else
  // Stage 1: the stage state is the start-of-step state, and the accumulator is only written.
  vec3 xs = s.position.xyz, vs = s.velocity.xyz;
  vec3 acc_x_in = vec3(0.0), acc_v_in = vec3(0.0);
#endif
  vec3 acc_x_out, acc_v_out;
  rk4_stage_node(RK4_STAGE, index, s.position.xyz, s.velocity.xyz, s.position.w, xs, vs, acc_x_in, acc_v_in, x1,
                 v1, acc_x_out, acc_v_out);
  o.accumulator_x = vec4(acc_x_out, 0.0);
  o.accumulator_v = vec4(acc_v_out, 0.0);
#else
#error update_pass.glsl needs one PASS_ define
#endif
  o.position = vec4(x1, s.position.w);
  o.velocity = vec4(v1, velocity_slot_w);
#endif
  return o;
}
