// What --snapshot-style mesh draws, built on the host from a run's final state: the cloth as a
// triangle mesh with per-vertex normals, and the scenario's colliders (the sphere, the ground) as
// meshes of their own. Plain C++ (no GL), so that tests can check the geometry without a context.
//
// A grid larger than the picture is sampled: every stride-th node in each direction and always the
// last, so that the mesh has at most max_side vertices a side (a 1024 x 1024 picture shows no more).
#pragma once

#include <cstdint>
#include <vector>

#include "core/model.hpp"

namespace sb {

struct MeshGeometry {
  std::vector<float> positions;        // 4 floats per vertex: xyz and, for the cloth, the node's mass slot
  std::vector<float> normals;          // 3 floats per vertex, unit length
  std::vector<int> nodes;              // the cloth vertex's node index in the grid; -1 for a collider's
  std::vector<std::uint32_t> indices;  // 3 per triangle
  size_t vertices() const { return nodes.size(); }
  size_t triangles() const { return indices.size() / 3; }
};

// The grid's sampled rows (or columns): 0, stride, 2 stride, ... and n - 1, with stride the
// smallest that keeps them at most max_side (>= 2).
std::vector<int> mesh_samples(int n, int max_side);

// The cloth: a vertex per sampled node (`samples`, mesh_samples' rows and columns), two triangles
// per cell of the sampled grid. A vertex's normal is the cross product of its tangents along the
// grid (central differences between its sampled neighbours, one-sided at the edges), normalised;
// where they are parallel or zero, +y.
MeshGeometry cloth_mesh(const HostState& state, const std::vector<int>& samples);

// A sphere of `rings` x `segments` quads (poles as fans), normals pointing out.
MeshGeometry sphere_mesh(dvec3 centre, double radius, int rings, int segments);

// The ground plane y = height, a square of half width `half` around (centre.x, centre.z), normal +y.
MeshGeometry ground_mesh(dvec3 centre, double height, double half);

}  // namespace sb
