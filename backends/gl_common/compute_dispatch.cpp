#include "compute_dispatch.hpp"

#include <GL/glew.h>

#include <algorithm>

namespace sb {

DispatchShape gl_compute_dispatch_shape(int n, const GlWorkgroup& g, const ComputeLimits& l) {
  DispatchShape d;
  const long long nodes = static_cast<long long>(n) * n;
  long long x = 0, y = 0;
  if (g.tiled()) {
    x = (n + g.x - 1) / g.x;
    y = (n + g.y - 1) / g.y;
  } else {
    const long long groups = (nodes + g.x - 1) / g.x;
    x = groups <= l.max_count_x ? groups : l.max_count_x;
    y = (groups + x - 1) / x;
  }
  d.groups = x * y;
  d.idle = d.groups * g.invocations() - nodes;
  if (x > l.max_count_x || y > l.max_count_y)
    d.problem = "grid " + std::to_string(n) + " needs " + std::to_string(x) + " x " + std::to_string(y) +
                " work groups of " + g.text() + ", more than GL_MAX_COMPUTE_WORK_GROUP_COUNT's " +
                std::to_string(l.max_count_x) + " x " + std::to_string(l.max_count_y);
  d.x = static_cast<int>(std::min<long long>(x, l.max_count_x));
  d.y = static_cast<int>(std::min<long long>(y, l.max_count_y));
  return d;
}

ComputeLimits compute_limits() {
  GLint size[2] = {0, 0}, count[2] = {0, 0}, invocations = 0;
  GLint64 block = 0;
  for (GLuint i = 0; i < 2; ++i) {
    glGetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_SIZE, i, &size[i]);
    glGetIntegeri_v(GL_MAX_COMPUTE_WORK_GROUP_COUNT, i, &count[i]);
  }
  glGetIntegerv(GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS, &invocations);
  glGetInteger64v(GL_MAX_SHADER_STORAGE_BLOCK_SIZE, &block);
  ComputeLimits l;
  l.max_size_x = size[0];
  l.max_size_y = size[1];
  l.max_count_x = count[0];
  l.max_count_y = count[1];
  l.max_invocations = invocations;
  l.max_block_bytes = block;
  return l;
}

}  // namespace sb
