// The compute renderer's per-point arithmetic for the CUDA rasteriser (--renderer cuda) and its
// host emulation: shaders/raster_common.glsl's projection and shaders/point_colour.glsl's colour,
// line for line (change them together). The renderer fills a RasterView with what it sets as the
// GLSL passes' uniforms, so a CUDA kernel draws through the same camera in the same colours.
//
// The image, as the GLSL resolve pass leaves the framebuffer: RGBA8 in one 32-bit word per pixel
// (red in the low byte, packUnorm4x8's order), rows from the bottom. Per pixel the rasteriser keeps
// one 64-bit value: the nearest point's depth bits above its colour, so one atomic min per point
// keeps the nearest point (ties in depth: the lower colour value). All bits set: no point.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

#include "core/physics.hpp"  // SB_HD

namespace sb {

struct RasterView {
  float view_projection[16];  // column-major, as GL takes it
  int width = 0, height = 0;
  float subpixel_steps = 256;        // 2^GL_SUBPIXEL_BITS
  float subpixel_step = 1.0f / 256;  // its reciprocal, exact (a power of two)
  int nodes_per_side = 0;
  float rest_origin[3], rest_step_u[3], rest_step_v[3];  // the initial layout (point_colour.glsl)
  float displacement_scale = 1;
  int grid_line_every = 0, grid_line_width = 1;
  std::uint32_t background = 0;  // RGBA8, packed as a pixel
};

constexpr std::uint64_t kRasterEmpty = ~std::uint64_t{0};

SB_HD float raster_clamp(float v, float lo, float hi) { return v < lo ? lo : (v > hi ? hi : v); }

SB_HD std::uint32_t raster_unorm8(float c) {
  return static_cast<std::uint32_t>(floorf(raster_clamp(c, 0.0f, 1.0f) * 255.0f + 0.5f));
}

// GLSL's packUnorm4x8 of (r, g, b, 1): round(clamp(c, 0, 1) * 255) per channel, red lowest.
SB_HD std::uint32_t raster_pack(float r, float g, float b) {
  return raster_unorm8(r) | (raster_unorm8(g) << 8) | (raster_unorm8(b) << 16) | (255u << 24);
}

// raster_common.glsl's project_to_pixel: the pixel GL_POINTS of size 1 would cover and the window
// depth's bits, or false for a point outside the view volume or the image.
SB_HD bool raster_project(const RasterView& v, float x, float y, float z, std::uint32_t* pixel,
                          std::uint32_t* depth_bits) {
  const float* m = v.view_projection;
  const float cx = m[0] * x + m[4] * y + m[8] * z + m[12];
  const float cy = m[1] * x + m[5] * y + m[9] * z + m[13];
  const float cz = m[2] * x + m[6] * y + m[10] * z + m[14];
  const float cw = m[3] * x + m[7] * y + m[11] * z + m[15];
  if (!(cw > 0.0f) || fabsf(cx) > cw || fabsf(cy) > cw || fabsf(cz) > cw) return false;
  const float nx = cx / cw, ny = cy / cw, nz = cz / cw;
  float wx = (nx * 0.5f + 0.5f) * static_cast<float>(v.width);
  float wy = (ny * 0.5f + 0.5f) * static_cast<float>(v.height);
  // Dividing by a power of two is multiplying by its exact reciprocal: the same bits as GLSL's
  // division, without an IEEE division's instructions (the projection kernel is compute-bound).
  wx = floorf(wx * v.subpixel_steps + 0.5f) * v.subpixel_step;
  wy = floorf(wy * v.subpixel_steps + 0.5f) * v.subpixel_step;
  const int px = static_cast<int>(ceilf(wx)) - 1, py = static_cast<int>(ceilf(wy)) - 1;
  if (px < 0 || py < 0 || px >= v.width || py >= v.height) return false;
  *pixel = static_cast<std::uint32_t>(py * v.width + px);
  const float depth = nz * 0.5f + 0.5f;
  std::uint32_t bits;
  memcpy(&bits, &depth, sizeof bits);
  *depth_bits = bits;
  return true;
}

// point_colour.glsl's point_colour, packed: pinned nodes red, the others by their displacement
// from the initial layout on a log scale, every grid_line_every-th row and column darker.
SB_HD std::uint32_t raster_point_colour(const RasterView& v, float x, float y, float z, float w, int index) {
  if (w < 0.0f) return raster_pack(1.0f, 0.25f, 0.2f);
  const int ix = index % v.nodes_per_side, iy = index / v.nodes_per_side;
  const float fx = static_cast<float>(ix), fy = static_cast<float>(iy);
  const float dx = x - (v.rest_origin[0] + fx * v.rest_step_u[0] + fy * v.rest_step_v[0]);
  const float dy = y - (v.rest_origin[1] + fx * v.rest_step_u[1] + fy * v.rest_step_v[1]);
  const float dz = z - (v.rest_origin[2] + fx * v.rest_step_u[2] + fy * v.rest_step_v[2]);
  const float t = raster_clamp(
      log2f(1.0f + 1000.0f * sqrtf(dx * dx + dy * dy + dz * dz) / v.displacement_scale) / log2f(1001.0f), 0.0f, 1.0f);
  float c[3];
  const float at_rest[3] = {0.2f, 0.4f, 0.95f}, middle[3] = {0.3f, 0.85f, 0.5f}, far[3] = {1.0f, 0.9f, 0.35f};
  for (int k = 0; k < 3; ++k)
    c[k] = t < 0.5f ? at_rest[k] + (middle[k] - at_rest[k]) * (2.0f * t)
                    : middle[k] + (far[k] - middle[k]) * (2.0f * t - 1.0f);
  const bool line = v.grid_line_every > 0 &&
                    (ix % v.grid_line_every < v.grid_line_width || iy % v.grid_line_every < v.grid_line_width);
  const float dim = line ? 0.6f : 1.0f;
  return raster_pack(c[0] * dim, c[1] * dim, c[2] * dim);
}

// One point's offer to its pixel, for the kernel and the host emulation alike: true, with the
// pixel and the 64-bit value to min into it, when the point is drawn and may beat raster[pixel].
// The depths are compared first: a point behind the pixel's nearest depth so far can never win
// it, and most points of a large grid are such, so their colour is not computed.
template <class Word>
SB_HD bool raster_offer(const RasterView& v, float x, float y, float z, float w, int index, const Word* raster,
                        std::uint32_t* pixel, Word* value) {
  std::uint32_t depth = 0;
  if (!raster_project(v, x, y, z, pixel, &depth)) return false;
  const Word there = raster[*pixel];
  if (depth > static_cast<std::uint32_t>(there >> 32)) return false;
  *value = (static_cast<Word>(depth) << 32) | raster_point_colour(v, x, y, z, w, index);
  return *value < there;
}

SB_HD std::uint32_t raster_resolved(const RasterView& v, std::uint64_t value) {
  return value == kRasterEmpty ? v.background : static_cast<std::uint32_t>(value & 0xFFFFFFFFu);
}

// The CUDA rasteriser's host emulation: the image it draws of n x n nodes of 4 floats each.
inline std::vector<std::uint32_t> rasterise_on_host(const RasterView& v, const float* xyzw, int n) {
  std::vector<std::uint64_t> raster(static_cast<size_t>(v.width) * static_cast<size_t>(v.height), kRasterEmpty);
  for (int i = 0; i < n * n; ++i) {
    const float* p = xyzw + 4 * static_cast<size_t>(i);
    std::uint32_t pixel = 0;
    std::uint64_t value = 0;
    if (raster_offer(v, p[0], p[1], p[2], p[3], i, raster.data(), &pixel, &value)) raster[pixel] = value;
  }
  std::vector<std::uint32_t> image(raster.size());
  for (size_t p = 0; p < raster.size(); ++p) image[p] = raster_resolved(v, raster[p]);
  return image;
}

// An image of that layout as RGB8 rows from the top (GlRenderer::read_rgb's, a PNG's).
inline std::vector<unsigned char> raster_rgb_rows(const std::vector<std::uint32_t>& image, int width, int height) {
  std::vector<unsigned char> rows(static_cast<size_t>(width) * static_cast<size_t>(height) * 3);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      const std::uint32_t p = image[static_cast<size_t>(height - 1 - y) * width + x];
      unsigned char* out = &rows[(static_cast<size_t>(y) * width + x) * 3];
      for (int c = 0; c < 3; ++c) out[c] = static_cast<unsigned char>((p >> (8 * c)) & 0xFFu);
    }
  return rows;
}

// n x n positions of a host state as the float4s a GPU backend holds (w: the mass slot).
template <class State> std::vector<float> raster_positions(const State& s) {
  std::vector<float> xyzw(4 * s.x.size());
  for (size_t i = 0; i < s.x.size(); ++i) {
    xyzw[4 * i + 0] = static_cast<float>(s.x[i].x);
    xyzw[4 * i + 1] = static_cast<float>(s.x[i].y);
    xyzw[4 * i + 2] = static_cast<float>(s.x[i].z);
    xyzw[4 * i + 3] = static_cast<float>(s.w[i]);
  }
  return xyzw;
}

}  // namespace sb
