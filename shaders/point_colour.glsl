// The colour of a node's point, one function for both renderers (points.vert and the compute
// rasteriser's raster_*.comp), so that they draw the same colours. Pinned nodes are red; every
// other node is coloured by how far it has moved from its place in the initial layout, on a
// logarithmic scale (blue at rest or within displacement_scale / 1000 of it, through green to
// yellow at displacement_scale and beyond: a sag of a thousandth of the cloth shows as well as a
// fold), and every grid_line_every-th row and column of nodes is darker: a still image of a large
// grid, where the points merge into a surface, then shows where the cloth moved and, through the
// lines, its shape.
uniform int nodes_per_side;
uniform vec3 rest_origin;  // node 0's initial position
uniform vec3 rest_step_u;  // from node (ix, iy) to (ix + 1, iy) in the initial layout
uniform vec3 rest_step_v;  // from node (ix, iy) to (ix, iy + 1)
uniform float displacement_scale;
uniform int grid_line_every;  // 0: no lines
uniform int grid_line_width;  // in nodes

// The arithmetic is `precise` so that the vertex and the compute stage round it alike.
vec3 point_colour(vec4 position, int index) {
  if (position.w < 0.0) return vec3(1.0, 0.25, 0.2);
  int ix = index % nodes_per_side, iy = index / nodes_per_side;
  precise vec3 rest = rest_origin + float(ix) * rest_step_u + float(iy) * rest_step_v;
  precise vec3 d = position.xyz - rest;
  precise float t = clamp(log2(1.0 + 1000.0 * sqrt(dot(d, d)) / displacement_scale) / log2(1001.0), 0.0, 1.0);
  const vec3 at_rest = vec3(0.2, 0.4, 0.95), middle = vec3(0.3, 0.85, 0.5), far = vec3(1.0, 0.9, 0.35);
  precise vec3 c = t < 0.5 ? at_rest + (middle - at_rest) * (2.0 * t) : middle + (far - middle) * (2.0 * t - 1.0);
  bool line = grid_line_every > 0 && (ix % grid_line_every < grid_line_width || iy % grid_line_every < grid_line_width);
  return line ? c * 0.6 : c;
}
