#pragma once

#include <string>
#include <vector>

namespace sb {

// Writes an RGB8 image, rows from the top; throws std::runtime_error when the file cannot be written.
void write_png_rgb(const std::string& path, int width, int height, const std::vector<unsigned char>& rgb);

}  // namespace sb
