// The renderer: the snapshot shows the cloth where its positions project, for GL buffers (gl_tf)
// and uploaded host positions (the CPU backends). Needs a GL 4.x context; skips without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <string>

#include "gl_backend_checks.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_renderer.hpp"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wsign-compare"
#define STB_IMAGE_IMPLEMENTATION
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

namespace {

sb::BackendOptions small_frame() {
  sb::BackendOptions o;
  o.resolution_x = 320;
  o.resolution_y = 240;  // not square, so that a swapped axis shows
  o.threads = 1;
  return o;
}

struct Box {
  double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
  void add(double x, double y) {
    x0 = std::min(x0, x);
    y0 = std::min(y0, y);
    x1 = std::max(x1, x);
    y1 = std::max(y1, y);
  }
};

struct Image {
  int width = 0, height = 0;
  std::vector<unsigned char> rgb;
  bool background(int x, int y) const {
    const unsigned char* p = &rgb[3 * (static_cast<size_t>(y) * width + x)];
    return p[0] == sb::GlRenderer::kBackground[0] && p[1] == sb::GlRenderer::kBackground[1] &&
           p[2] == sb::GlRenderer::kBackground[2];
  }
};

Image load_png(const std::string& path) {
  Image im;
  int channels = 0;
  unsigned char* data = stbi_load(path.c_str(), &im.width, &im.height, &channels, 3);
  if (!data) throw std::runtime_error("cannot read " + path);
  im.rgb.assign(data, data + static_cast<size_t>(im.width) * im.height * 3);
  stbi_image_free(data);
  return im;
}

// Runs `backend` for some frames through a renderer, writes the snapshot, and checks that it is
// not blank and that its drawn pixels span the box the final positions project to.
void expect_snapshot_matches_projection(const std::string& backend) {
  sb::BackendOptions o = small_frame();
  sb::GlRenderer renderer(o);
  sb::RunSetup setup(sbtest::builtin("paper"), 24, sb::Integrator::SemiImplicitEuler);
  renderer.begin_run(setup);
  sb::HostState s = sbtest::run_backend(backend, setup, 30, o, &renderer);
  std::string png = sbtest::temp_dir() + "/" + backend + ".png";
  renderer.write_png(png);
  Image im = load_png(png);
  ASSERT_EQ(im.width, 320);
  ASSERT_EQ(im.height, 240);

  Box drawn;
  size_t drawn_pixels = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      if (!im.background(x, y)) {
        drawn.add(x, y);
        ++drawn_pixels;
      }
  // Not blank: 576 nodes, many of them on pixels of their own.
  EXPECT_GT(drawn_pixels, 200u);

  Box projected;
  for (const auto& x : s.x) {
    sb::GlRenderer::ImagePoint p = renderer.world_to_pixel(x);
    ASSERT_TRUE(p.in_front);
    projected.add(p.x, p.y);
  }
  // The whole cloth is in the picture, and the drawn pixels' box is the projected one, to the
  // point's half size plus a pixel for rasterisation's rounding.
  EXPECT_GT(projected.x0, 0);
  EXPECT_GT(projected.y0, 0);
  EXPECT_LT(projected.x1, im.width);
  EXPECT_LT(projected.y1, im.height);
  const double slack = renderer.point_size() / 2 + 1;
  EXPECT_NEAR(drawn.x0, projected.x0, slack);
  EXPECT_NEAR(drawn.x1 + 1, projected.x1, slack);  // pixel x covers [x, x + 1)
  EXPECT_NEAR(drawn.y0, projected.y0, slack);
  EXPECT_NEAR(drawn.y1 + 1, projected.y1, slack);
  // And the box is a real part of the frame, not a speck.
  EXPECT_GT(projected.x1 - projected.x0, 40);
  EXPECT_GT(projected.y1 - projected.y0, 20);
}

TEST(GlRenderer, GlTfSnapshotShowsTheClothWhereItsPositionsProject) {
  SKIP_WITHOUT_GL();
  expect_snapshot_matches_projection("gl_tf");
}

TEST(GlRenderer, CpuSnapshotShowsTheClothWhereItsPositionsProject) {
  SKIP_WITHOUT_GL();
  expect_snapshot_matches_projection("cpu_naive");
}

TEST(GlRenderer, TimesEveryDrawAndRefusesASnapshotBeforeAnyDraw) {
  SKIP_WITHOUT_GL();
  sb::GlRenderer renderer(small_frame());
  sb::RunSetup setup(sbtest::builtin("paper"), 16, sb::Integrator::ExplicitEuler);
  renderer.begin_run(setup);
  EXPECT_THROW(renderer.write_png(sbtest::temp_dir() + "/none.png"), std::runtime_error);
  std::vector<float> xyzw(4 * 16 * 16, 0.0f);
  EXPECT_GT(renderer.draw_host_positions(xyzw.data(), 16), 0.0);
  EXPECT_FALSE(renderer.timer().describe().empty());
  EXPECT_THROW(renderer.write_png("/nonexistent-folder/x.png"), std::runtime_error);
}

TEST(GlRenderer, TooLargeAResolutionIsABackendError) {
  SKIP_WITHOUT_GL();
  sb::BackendOptions o;
  o.resolution_x = 1 << 20;
  o.resolution_y = 16;
  try {
    sb::GlRenderer renderer(o);
    FAIL() << "a 1048576 x 16 framebuffer was made";
  } catch (const sb::BackendError& e) {
    EXPECT_NE(std::string(e.what()).find("--resolution"), std::string::npos) << e.what();
  }
}

// The driver's --snapshot: one PNG per run, named after it.
TEST(GlRenderer, SweepWritesOneSnapshotPerRun) {
  SKIP_WITHOUT_GL();
  std::string dir = sbtest::temp_dir();
  auto r = sbtest::run_command(sbtest::springbench() +
                               " run --quiet --backend gl_tf,cpu_naive --integrator verlet --grid 16 --frames 3 "
                               "--warmup 0 --resolution 128x96 --snapshot " + dir + " --out " + dir + "/out.h5");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* name : {"/gl_tf_verlet_16.png", "/cpu_naive_verlet_16.png"}) {
    Image im = load_png(dir + name);
    EXPECT_EQ(im.width, 128);
    EXPECT_EQ(im.height, 96);
  }
}

}  // namespace

#else

TEST(GlRenderer, NotBuilt) { GTEST_SKIP() << "built without GL (CMake found no EGL, OpenGL or GLEW)"; }

#endif
