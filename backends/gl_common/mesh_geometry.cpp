#include "mesh_geometry.hpp"

#include <algorithm>
#include <cmath>

namespace sb {

namespace {

void add_vertex(MeshGeometry& m, dvec3 p, double w, dvec3 normal, int node) {
  for (double c : {p.x, p.y, p.z, w}) m.positions.push_back(static_cast<float>(c));
  for (double c : {normal.x, normal.y, normal.z}) m.normals.push_back(static_cast<float>(c));
  m.nodes.push_back(node);
}

// Two triangles of the quad a-b-c-d (counter-clockwise).
void add_quad(MeshGeometry& m, std::uint32_t a, std::uint32_t b, std::uint32_t c, std::uint32_t d) {
  for (std::uint32_t i : {a, b, c, a, c, d}) m.indices.push_back(i);
}

dvec3 cross3(dvec3 a, dvec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

}  // namespace

std::vector<int> mesh_samples(int n, int max_side) {
  max_side = std::max(max_side, 2);
  int stride = 1;
  while ((n - 1 + stride - 1) / stride + 1 > max_side) ++stride;
  std::vector<int> s;
  for (int i = 0; i < n - 1; i += stride) s.push_back(i);
  s.push_back(n - 1);
  return s;
}

MeshGeometry cloth_mesh(const HostState& state, const std::vector<int>& s) {
  const int n = state.n;
  const int side = static_cast<int>(s.size());
  auto at = [&](int i, int j) { return state.x[static_cast<size_t>(s[j]) * n + s[i]]; };
  MeshGeometry m;
  m.positions.reserve(static_cast<size_t>(side) * side * 4);
  for (int j = 0; j < side; ++j)
    for (int i = 0; i < side; ++i) {
      const dvec3 du = at(std::min(i + 1, side - 1), j) - at(std::max(i - 1, 0), j);
      const dvec3 dv = at(i, std::min(j + 1, side - 1)) - at(i, std::max(j - 1, 0));
      dvec3 normal = cross3(dv, du);
      const double len = std::sqrt(dot(normal, normal));
      normal = len > 0 && std::isfinite(len) ? normal * (1.0 / len) : dvec3{0, 1, 0};
      const size_t node = static_cast<size_t>(s[j]) * n + s[i];
      add_vertex(m, state.x[node], state.w[node], normal, static_cast<int>(node));
    }
  for (int j = 0; j + 1 < side; ++j)
    for (int i = 0; i + 1 < side; ++i) {
      const std::uint32_t a = static_cast<std::uint32_t>(j * side + i);
      add_quad(m, a, a + 1, a + 1 + side, a + side);
    }
  return m;
}

MeshGeometry sphere_mesh(dvec3 centre, double radius, int rings, int segments) {
  MeshGeometry m;
  for (int r = 0; r <= rings; ++r) {
    const double theta = M_PI * r / rings;  // from the top
    for (int k = 0; k <= segments; ++k) {
      const double phi = 2 * M_PI * k / segments;
      const dvec3 normal{std::sin(theta) * std::cos(phi), std::cos(theta), std::sin(theta) * std::sin(phi)};
      add_vertex(m, centre + normal * radius, 0, normal, -1);
    }
  }
  for (int r = 0; r < rings; ++r)
    for (int k = 0; k < segments; ++k) {
      const std::uint32_t a = static_cast<std::uint32_t>(r * (segments + 1) + k);
      add_quad(m, a, a + 1, a + 1 + segments + 1, a + segments + 1);
    }
  return m;
}

MeshGeometry ground_mesh(dvec3 centre, double height, double half) {
  MeshGeometry m;
  for (dvec3 corner : {dvec3{-half, 0, -half}, dvec3{half, 0, -half}, dvec3{half, 0, half}, dvec3{-half, 0, half}})
    add_vertex(m, dvec3{centre.x + corner.x, height, centre.z + corner.z}, 0, dvec3{0, 1, 0}, -1);
  add_quad(m, 0, 1, 2, 3);
  return m;
}

}  // namespace sb
