// gl_compute's checks of what the context offers, apart from the backend so that tests can
// give them versions and limits no real context here has.
#pragma once

#include <functional>
#include <string>

namespace sb {

// "" when a context of OpenGL major.minor with these extensions runs compute shaders over shader
// storage buffers as gl_compute's (#version 430) shaders need: OpenGL 4.3. Otherwise the reason.
std::string gl_compute_support_problem(int major, int minor, const std::function<bool(const std::string&)>& has_extension);

// "" when a work group of `size` invocations fits the context's limits
// (GL_MAX_COMPUTE_WORK_GROUP_SIZE[0], GL_MAX_COMPUTE_WORK_GROUP_INVOCATIONS), else the reason.
std::string gl_compute_workgroup_problem(int size, int max_size_x, int max_invocations);

// The work groups of a dispatch over `nodes` nodes: ceil(nodes / workgroup) groups, in one row
// where they fit GL_MAX_COMPUTE_WORK_GROUP_COUNT[0] (max_count_x), else in rows of max_count_x
// (update.comp numbers them row by row; those past the last node return).
struct DispatchShape {
  long long groups = 0;
  int x = 0, y = 0;
};
DispatchShape gl_compute_dispatch_shape(long long nodes, int workgroup, int max_count_x);

}  // namespace sb
