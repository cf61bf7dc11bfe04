// stb_image_write's one implementation in the binary (libstb-dev).
#include "png_writer.hpp"

#include <stdexcept>

#include "core/results_file.hpp"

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
  // Encoded in memory, then written whole with every step checked (stb's own file writer checks
  // neither its writes nor the close: on a full disk it leaves an empty file and reports success).
  std::vector<unsigned char> png;
  auto append = [](void* context, void* data, int size) {
    auto* out = static_cast<std::vector<unsigned char>*>(context);
    out->insert(out->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + size);
  };
  if (!stbi_write_png_to_func(append, &png, width, height, 3, rgb.data(), width * 3))
    throw std::runtime_error("cannot encode PNG " + path);
  write_whole_file(path, std::string(png.begin(), png.end()));
}

}  // namespace sb
