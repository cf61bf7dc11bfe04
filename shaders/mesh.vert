// The mesh snapshot (--snapshot-style mesh): a run's final state drawn once after the run, not
// timed, as a lit triangle mesh. Cloth vertices take their colour from point_colour.glsl, as the
// points do (displacement, pinned nodes, grid lines); the colliders' vertices (node < 0) take
// solid_colour.
layout(location = 0) in vec4 position;  // xyz + the cloth node's mass slot
layout(location = 1) in vec3 normal;
layout(location = 2) in int node;       // the cloth vertex's node index; -1 for a collider

uniform mat4 view_projection;
uniform vec3 solid_colour;

out vec3 world_position;
out vec3 world_normal;
out vec3 base_colour;

void main() {
  gl_Position = view_projection * vec4(position.xyz, 1.0);
  world_position = position.xyz;
  world_normal = normal;
  base_colour = node >= 0 ? point_colour(position, node) : solid_colour;
}
