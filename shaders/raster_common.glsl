// What both passes of the compute renderer share: the position buffer, the per-pixel buffer the
// first pass writes and the second resolves, and the projection of a node onto a pixel.
//
// RASTER_ATOMIC64 (GL_ARB_gpu_shader_int64 with GL_NV_shader_atomic_int64): one 64-bit value per
// pixel, the point's depth in the high 32 bits and its RGBA8 colour in the low 32, so that one
// atomicMin per point keeps the nearest point's colour. Without it (llvmpipe, for one), two 32-bit
// values per pixel: the nearest depth (first pass) and the lowest index of the points at that
// depth (a second projection pass); the resolve colours that point. All bits set: no point.
layout(std430, binding = 0) restrict readonly buffer Positions { vec4 positions[]; };
#ifdef RASTER_ATOMIC64
layout(std430, binding = 1) restrict buffer Raster { uint64_t raster[]; };
#else
layout(std430, binding = 1) restrict buffer RasterDepth { uint raster_depth[]; };
layout(std430, binding = 2) restrict buffer RasterIndex { uint raster_index[]; };
#endif

uniform mat4 view_projection;
uniform ivec2 image_size;
uniform int position_stride;  // vec4s from one node to the next
uniform float subpixel_steps;  // 2^GL_SUBPIXEL_BITS

vec4 node_position(uint index) { return positions[index * uint(position_stride)]; }

// Where GL_POINTS would draw a node of point size 1: clipped to the view volume (a point outside
// it is not drawn), the window position snapped to the rasteriser's sub-pixel grid as GL's is,
// then the pixel whose centre lies in the point's square [x - 1/2, x + 1/2) x [y - 1/2, y + 1/2):
// a point on a pixel's edge belongs to the pixel below and to the left, as llvmpipe draws it
// (without the snapping and this rule, some points land one pixel off). The depth is the window depth's bits (non-negative
// floats order as their bits do). The same view_projection * vec4(p, 1) as points.vert.
bool project_to_pixel(vec3 p, out uint pixel, out uint depth_bits) {
  vec4 clip = view_projection * vec4(p, 1.0);
  if (!(clip.w > 0.0) || any(greaterThan(abs(clip.xyz), vec3(clip.w)))) return false;
  vec3 ndc = clip.xyz / clip.w;
  vec2 window = (ndc.xy * 0.5 + 0.5) * vec2(image_size);
  window = floor(window * subpixel_steps + 0.5) / subpixel_steps;
  ivec2 xy = ivec2(ceil(window)) - 1;
  if (any(lessThan(xy, ivec2(0))) || any(greaterThanEqual(xy, image_size))) return false;
  pixel = uint(xy.y * image_size.x + xy.x);
  depth_bits = floatBitsToUint(ndc.z * 0.5 + 0.5);
  return true;
}
