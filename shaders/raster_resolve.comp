// The compute renderer's resolve pass: one invocation per pixel writes the nearest point's colour,
// or the background, into the framebuffer's colour texture (what snapshots read), and empties the
// pixel for the next frame.
layout(local_size_x = 16, local_size_y = 16) in;

layout(rgba8, binding = 0) restrict writeonly uniform image2D colour_image;
uniform vec3 background;

void main() {
  ivec2 xy = ivec2(gl_GlobalInvocationID.xy);
  if (any(greaterThanEqual(xy, image_size))) return;
  uint pixel = uint(xy.y * image_size.x + xy.x);
  vec4 colour = vec4(background, 1.0);
#ifdef RASTER_ATOMIC64
  uint64_t value = raster[pixel];
  if (value != 0xFFFFFFFFFFFFFFFFul) colour = unpackUnorm4x8(uint(value & 0xFFFFFFFFul));
  raster[pixel] = 0xFFFFFFFFFFFFFFFFul;
#else
  uint index = raster_index[pixel];
  if (index != 0xFFFFFFFFu) colour = vec4(point_colour(node_position(index), int(index)), 1.0);
  raster_depth[pixel] = 0xFFFFFFFFu;
  raster_index[pixel] = 0xFFFFFFFFu;
#endif
  imageStore(colour_image, xy, colour);
}
