// shaders/*, built into the binary at build time (cmake/embed_files.cmake, from
// backends/gl_common/CMakeLists.txt), for the shader programs of gl_util.hpp.
#pragma once

#include <vector>

#include "core/embedded.hpp"

namespace sb {

const std::vector<EmbeddedFile>& embedded_shaders();

}  // namespace sb
