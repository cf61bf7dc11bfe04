// Shared by the CUDA tests (test_cuda_emulation.cpp runs everywhere, test_cuda_gpu.cpp needs a
// GPU): the scenario that puts every code path of a node update in play, and the block shapes.
#pragma once

#include <string>
#include <vector>

#include "core/integrators.hpp"
#include "core/model.hpp"
#include "core/scenario.hpp"

namespace sbtest {

// A 2 x 2 cloth pinned at its top corners whose free edge is dragged down, starting partly inside
// a sphere (so the sphere pushes nodes out from the first substep) just above the ground (which
// the falling edge reaches within a few frames): pinned, dragged, collided and free nodes, all
// spring kinds and the grid's edges, on grids that 8 x 8 blocks do not divide.
inline sb::Scenario everything_scenario() {
  return sb::parse_scenario(R"({
    "name": "cuda_everything", "grid_sizes": [20],
    "layout": {"orientation": "horizontal", "origin": [-1, 1, -1], "extent": [2, 2]},
    "mass": 0.01,
    "springs": {"structural": {"ks": 5, "kd": 0.02}, "shear": {"ks": 4, "kd": 0.02}, "bend": {"ks": 1, "kd": 0.01}},
    "damping": 0.01, "gravity": [0, -9.81, 0], "dt": 0.016666666666666666, "substeps": 4,
    "frames": 12, "warmup": 0,
    "pinned": {"pattern": "top_corners"},
    "drag": {"node": {"uv": [0.5, 1.0]},
             "keyframes": [{"frame": 0, "offset": [0, 0, 0]}, {"frame": 6, "offset": [0, -0.2, 0.05]}]},
    "ground": {"enabled": true, "height": 0.9},
    "sphere": {"enabled": true, "centre": [0.1, 0.75, 0.2], "radius": 0.3}
  })",
                            "test:cuda_everything");
}

inline const std::vector<sb::Integrator>& all_integrator_ids() {
  static const std::vector<sb::Integrator> ids = [] {
    std::vector<sb::Integrator> v;
    for (const auto& i : sb::all_integrators()) v.push_back(i.id);
    return v;
  }();
  return ids;
}

struct BlockShape {
  int x, y;
  std::string text() const { return std::to_string(x) + "x" + std::to_string(y); }
};
// The paper's 8 x 8, and shapes that divide none of the test grids, a 1-wide row, and blocks
// narrower or shorter than the 2-node halo.
inline const std::vector<BlockShape>& test_block_shapes() {
  static const std::vector<BlockShape> shapes = {{8, 8}, {16, 4}, {7, 5}, {32, 1}, {1, 32}, {3, 2}};
  return shapes;
}

}  // namespace sbtest
