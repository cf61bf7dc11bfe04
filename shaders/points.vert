// The points renderer (GL_POINTS): one point per node, straight from a position buffer (xyz and
// the mass slot), coloured by point_colour.glsl.
layout(location = 0) in vec4 position;  // w < 0 marks a pinned node

uniform mat4 view_projection;

out vec3 colour;

void main() {
  gl_Position = view_projection * vec4(position.xyz, 1.0);
  colour = point_colour(position, gl_VertexID);
}
