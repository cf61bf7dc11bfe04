// The renderer's points: one per node, straight from a position buffer (xyz + the mass slot).
layout(location = 0) in vec4 position;  // w < 0 marks a pinned node

uniform mat4 view_projection;
uniform int nodes_per_side;

out vec3 colour;

void main() {
  gl_Position = view_projection * vec4(position.xyz, 1.0);
  if (position.w < 0.0) {
    colour = vec3(1.0, 0.25, 0.2);
    return;
  }
  // A gradient across the grid, so that folds and twists show in a still image.
  float last = float(max(nodes_per_side - 1, 1));
  float u = float(gl_VertexID % nodes_per_side) / last;
  float v = float(gl_VertexID / nodes_per_side) / last;
  colour = mix(vec3(0.25, 0.55, 0.95), vec3(0.95, 0.85, 0.3), 0.5 * (u + v));
}
