// stb_image_write's one implementation in the binary (libstb-dev).
#include "png_writer.hpp"

#include <unistd.h>

#include <cstdio>
#include <stdexcept>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wsign-compare"
#define STB_IMAGE_WRITE_IMPLEMENTATION
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop

namespace sb {

void write_png_rgb(const std::string& path, int width, int height, const std::vector<unsigned char>& rgb) {
  if (rgb.size() != static_cast<size_t>(width) * height * 3) throw std::runtime_error("write_png: wrong image size");
  // Written beside the path and renamed onto it, so that a sweep killed mid-write leaves no
  // half-written picture under the run's name.
  const std::string partial = path + ".partial-" + std::to_string(getpid());
  if (!stbi_write_png(partial.c_str(), width, height, 3, rgb.data(), width * 3)) {
    std::remove(partial.c_str());
    throw std::runtime_error("cannot write PNG " + path);
  }
  if (std::rename(partial.c_str(), path.c_str()) != 0) {
    std::remove(partial.c_str());
    throw std::runtime_error("cannot write PNG " + path + " (renaming " + partial + " onto it failed)");
  }
}

}  // namespace sb
