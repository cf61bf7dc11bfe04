// The mesh snapshot's geometry (backends/gl_common/mesh_geometry.hpp), checked on the host: the
// sampling of large grids, the cloth's triangles and normals, the colliders' surfaces.
#include <gtest/gtest.h>

#include <cmath>

#include "test_util.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/mesh_geometry.hpp"

namespace {

sb::dvec3 vertex(const sb::MeshGeometry& m, size_t k) {
  return {m.positions[4 * k], m.positions[4 * k + 1], m.positions[4 * k + 2]};
}
sb::dvec3 normal(const sb::MeshGeometry& m, size_t k) {
  return {m.normals[3 * k], m.normals[3 * k + 1], m.normals[3 * k + 2]};
}

TEST(MeshGeometry, SamplesKeepTheFirstAndLastNodeAndAtMostMaxSide) {
  EXPECT_EQ(sb::mesh_samples(5, 1024), (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(sb::mesh_samples(7, 3), (std::vector<int>{0, 3, 6}));
  EXPECT_EQ(sb::mesh_samples(8, 3), (std::vector<int>{0, 4, 7}));  // stride 4, then the last node
  for (int n : {2, 3, 1024, 1025, 2048, 4097, 8192}) {
    SCOPED_TRACE("n = " + std::to_string(n));
    const std::vector<int> s = sb::mesh_samples(n, 1024);
    ASSERT_GE(s.size(), 2u);
    EXPECT_LE(s.size(), 1024u);
    EXPECT_EQ(s.front(), 0);
    EXPECT_EQ(s.back(), n - 1);
    const int stride = s[1] - s[0];
    for (size_t i = 1; i + 1 < s.size(); ++i) EXPECT_EQ(s[i] - s[i - 1], stride);
    EXPECT_LE(s.back() - s[s.size() - 2], stride);
    // The smallest stride that fits: one less would give more than 1024 samples.
    if (stride > 1) {
      EXPECT_GT((n - 1 + stride - 2) / (stride - 1) + 1, 1024);
    }
  }
}

TEST(MeshGeometry, AFlatClothHasVerticalNormalsAndTwoTrianglesPerCell) {
  sb::RunSetup setup(sbtest::builtin("drape"), 12, sb::Integrator::ExplicitEuler);  // horizontal, y = 1.5
  const sb::HostState& s = setup.initial_state();
  sb::MeshGeometry m = sb::cloth_mesh(s, sb::mesh_samples(s.n, 1024));
  ASSERT_EQ(m.vertices(), 144u);
  EXPECT_EQ(m.triangles(), 2u * 11 * 11);
  for (std::uint32_t i : m.indices) EXPECT_LT(i, m.vertices());
  for (size_t k = 0; k < m.vertices(); ++k) {
    const size_t node = static_cast<size_t>(m.nodes[k]);
    EXPECT_EQ(node, k);  // no sampling at this size
    EXPECT_EQ(vertex(m, k).x, float(s.x[node].x));
    EXPECT_EQ(vertex(m, k).y, float(s.x[node].y));
    EXPECT_EQ(m.positions[4 * k + 3], float(s.w[node]));
    EXPECT_NEAR(std::abs(normal(m, k).y), 1.0, 1e-6);
  }
  // Each triangle's vertices are neighbours in the grid: a cell's corners.
  for (size_t t = 0; t < m.triangles(); ++t)
    for (int a = 0; a < 3; ++a) {
      const int i = m.nodes[m.indices[3 * t + a]], j = m.nodes[m.indices[3 * t + (a + 1) % 3]];
      EXPECT_LE(std::abs(i % 12 - j % 12), 1);
      EXPECT_LE(std::abs(i / 12 - j / 12), 1);
    }
}

TEST(MeshGeometry, ANormalIsPerpendicularToATiltedClothAndLargeGridsAreSampled) {
  // The plane y = 0.5 x + 0.25 z through a 40 x 40 grid, sampled to 10 x 10 vertices.
  sb::HostState s;
  s.resize(40);
  for (int j = 0; j < 40; ++j)
    for (int i = 0; i < 40; ++i) {
      const size_t k = static_cast<size_t>(j) * 40 + i;
      s.x[k] = {0.1 * i, 0.05 * i + 0.025 * j, 0.1 * j};
      s.w[k] = 1;
    }
  sb::MeshGeometry m = sb::cloth_mesh(s, sb::mesh_samples(s.n, 10));
  ASSERT_LE(m.vertices(), 100u);
  const sb::dvec3 plane_normal = sb::dvec3{-0.5, 1.0, -0.25} * (1.0 / std::sqrt(1.3125));
  for (size_t k = 0; k < m.vertices(); ++k) {
    EXPECT_NEAR(std::abs(sb::dot(normal(m, k), plane_normal)), 1.0, 1e-6) << k;
    const sb::dvec3 p = vertex(m, k), q = s.x[static_cast<size_t>(m.nodes[k])];
    EXPECT_NEAR(p.y, q.y, 1e-6);
  }
  EXPECT_EQ(m.nodes.back(), 40 * 40 - 1);  // the last node is a vertex
}

TEST(MeshGeometry, ACollapsedClothGetsFiniteNormals) {
  sb::HostState s;
  s.resize(4);
  for (size_t k = 0; k < s.nodes(); ++k) s.w[k] = 1;  // every node at the origin
  sb::MeshGeometry m = sb::cloth_mesh(s, sb::mesh_samples(s.n, 1024));
  for (size_t k = 0; k < m.vertices(); ++k) EXPECT_EQ(normal(m, k).y, 1.0f);
}

TEST(MeshGeometry, TheSphereAndTheGroundLieOnTheirSurfaces) {
  const sb::dvec3 c{0.5, 1.0, -2.0};
  sb::MeshGeometry sphere = sb::sphere_mesh(c, 0.3, 8, 16);
  EXPECT_EQ(sphere.triangles(), 2u * 8 * 16);
  for (size_t k = 0; k < sphere.vertices(); ++k) {
    const sb::dvec3 d = vertex(sphere, k) - c;
    EXPECT_NEAR(std::sqrt(sb::dot(d, d)), 0.3, 1e-6);
    EXPECT_NEAR(sb::dot(normal(sphere, k), d * (1.0 / 0.3)), 1.0, 1e-5);  // pointing out
    EXPECT_EQ(sphere.nodes[k], -1);
  }
  sb::MeshGeometry ground = sb::ground_mesh(c, -0.5, 2.0);
  EXPECT_EQ(ground.triangles(), 2u);
  for (size_t k = 0; k < ground.vertices(); ++k) {
    EXPECT_EQ(vertex(ground, k).y, -0.5);
    EXPECT_NEAR(std::abs(vertex(ground, k).x - c.x), 2.0, 1e-6);
    EXPECT_NEAR(std::abs(vertex(ground, k).z - c.z), 2.0, 1e-6);
    EXPECT_EQ(normal(ground, k).y, 1.0);
  }
}

}  // namespace

#else

TEST(MeshGeometry, NotBuilt) {
  GTEST_SKIP() << "built without GL (CMake found no EGL, OpenGL or GLEW): no mesh snapshots";
}

#endif
