// Counting pixels of the renderer's RGB8 images (GlRenderer::read_rgb), for the tests that compare
// renderers, render paths and the CUDA rasteriser. Needs the GL build (GlRenderer::kBackground).
#pragma once

#include <cstddef>
#include <vector>

#include "backends/gl_common/gl_renderer.hpp"

namespace sbtest {

// Pixels that differ between two RGB8 images of the same size.
inline size_t differing_pixels(const std::vector<unsigned char>& a, const std::vector<unsigned char>& b) {
  size_t count = 0;
  for (size_t i = 0; i + 2 < a.size(); i += 3) count += a[i] != b[i] || a[i + 1] != b[i + 1] || a[i + 2] != b[i + 2];
  return count;
}

// Pixels of another colour than the renderer's background: something was drawn there.
inline size_t drawn_pixels(const std::vector<unsigned char>& rgb) {
  size_t count = 0;
  for (size_t i = 0; i + 2 < rgb.size(); i += 3)
    count += rgb[i] != sb::GlRenderer::kBackground[0] || rgb[i + 1] != sb::GlRenderer::kBackground[1] ||
             rgb[i + 2] != sb::GlRenderer::kBackground[2];
  return count;
}

}  // namespace sbtest
