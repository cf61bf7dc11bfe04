// Text files built into the binary at build time (cmake/embed_files.cmake): the built-in
// scenarios here, the shaders in backends/gl_common/embedded_shaders.hpp.
#pragma once

#include <string>
#include <vector>

namespace sb {

struct EmbeddedFile {
  const char* name;  // file name without its folder, e.g. "paper.json"
  const char* text;
};

const std::vector<EmbeddedFile>& embedded_scenarios();  // bench/scenarios/*.json

// The embedded file of that name, or nullptr.
const EmbeddedFile* find_embedded(const std::vector<EmbeddedFile>& files, const std::string& name);

}  // namespace sb
