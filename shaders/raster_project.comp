// The compute renderer's projection pass: one invocation per node, which projects it (the same
// camera as GL_POINTS, raster_common.glsl) and keeps it in its pixel if it is the nearest there.
// The host dispatches a 1-D or, beyond GL_MAX_COMPUTE_WORK_GROUP_COUNT[0], a 2-D grid of groups.
// Variants: RASTER_ATOMIC64 (depth and colour in one atomicMin); otherwise DEPTH_PASS (the
// nearest depth) then INDEX_PASS (the lowest index at that depth).
layout(local_size_x = WORKGROUP_SIZE) in;

void main() {
  uint index = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * gl_WorkGroupSize.x + gl_LocalInvocationID.x;
  if (index >= uint(nodes_per_side * nodes_per_side)) return;
  vec4 p = node_position(index);
  uint pixel, depth;
  if (!project_to_pixel(p.xyz, pixel, depth)) return;
#if defined(RASTER_ATOMIC64)
  uint64_t value = (uint64_t(depth) << 32) | uint64_t(packUnorm4x8(vec4(point_colour(p, int(index)), 1.0)));
  // Most points at large grids lose to one already there: read before paying for the atomic.
  if (value < raster[pixel]) atomicMin(raster[pixel], value);
#elif defined(DEPTH_PASS)
  if (depth < raster_depth[pixel]) atomicMin(raster_depth[pixel], depth);
#else
  if (raster_depth[pixel] == depth) atomicMin(raster_index[pixel], index);
#endif
}
