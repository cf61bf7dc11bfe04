// The mesh snapshot's lighting: an ambient term and one directional light, two-sided (the cloth's
// side that faces the camera is lit, whichever way its normal points).
in vec3 world_position;
in vec3 world_normal;
in vec3 base_colour;

uniform vec3 eye;              // the camera's position
uniform vec3 light_direction;  // towards the light, unit length

layout(location = 0) out vec4 frag_colour;

void main() {
  vec3 n = normalize(world_normal);
  if (dot(n, eye - world_position) < 0.0) n = -n;
  float diffuse = max(dot(n, light_direction), 0.0);
  frag_colour = vec4(base_colour * (0.3 + 0.7 * diffuse), 1.0);
}
