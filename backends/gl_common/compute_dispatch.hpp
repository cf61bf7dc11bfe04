// Compute-shader dispatches over the grid, for every user of GL compute shaders (gl_compute's
// passes and the renderer's compute rasteriser): the context's limits and the work groups that
// cover an n x n grid within them.
#pragma once

#include <string>

#include "core/backend.hpp"

namespace sb {

// The context's compute limits that a work group and its dispatch must fit.
struct ComputeLimits {
  int max_size_x = 0, max_size_y = 0, max_invocations = 0;  // GL_MAX_COMPUTE_WORK_GROUP_SIZE[0], [1], _INVOCATIONS
  int max_count_x = 0, max_count_y = 0;                     // GL_MAX_COMPUTE_WORK_GROUP_COUNT[0], [1]
  long long max_block_bytes = 0;                            // GL_MAX_SHADER_STORAGE_BLOCK_SIZE
};

// The current context's limits (it must support compute shaders).
ComputeLimits compute_limits();

// The work groups of a dispatch over an n x n grid. Consecutive nodes: ceil(n^2 / size) groups, in
// one row where they fit max_count_x, else in rows of max_count_x (update.comp numbers them row by
// row; those past the last node return). A tile: ceil(n / x) by ceil(n / y) groups. `problem`
// says why the grid needs more groups than the limits allow ("" when it fits).
struct DispatchShape {
  long long groups = 0;
  int x = 0, y = 0;
  long long idle = 0;  // invocations outside the grid
  std::string problem;
};
DispatchShape gl_compute_dispatch_shape(int n, const GlWorkgroup& workgroup, const ComputeLimits& limits);

}  // namespace sb
