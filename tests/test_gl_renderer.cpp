// The renderer: the snapshot shows the cloth where its positions project, for GL buffers (gl_tf)
// and uploaded host positions (the CPU backends). Needs a GL 4.x context; skips without one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include "core/h5.hpp"
#include "gl_backend_checks.hpp"

#if SPRINGBENCH_HAVE_GL
#include "backends/gl_common/gl_context.hpp"
#include "backends/gl_common/gl_renderer.hpp"
#include "rgb_images.hpp"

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

// ---------------------------------------------------------------------------------------------
// The compute renderer against GL_POINTS.

sb::BackendOptions with_renderer(const std::string& renderer, int side) {
  sb::BackendOptions o;
  o.renderer = renderer;
  o.resolution_x = o.resolution_y = side;
  o.threads = 1;
  return o;
}

using sbtest::differing_pixels;
using sbtest::drawn_pixels;

// Both renderers draw the last frame of the same run of `backend`; the images must agree on at
// least 99.9% of the pixels. Where GL_POINTS draws points of one pixel (below 768 x 768) the two
// draw the same thing: the same projection, the nearest point, the same colour; they may differ
// only where two points of a pixel tie in depth (GL_POINTS keeps the first drawn of depths
// equal to its 24-bit depth buffer's precision, the compute renderer the nearest in float).
void expect_compute_image_equals_points_image(const std::string& backend, int n, long long frames) {
  const int side = 512;
  sb::RunSetup setup(sbtest::builtin("paper"), n, sb::Integrator::SemiImplicitEuler);
  std::map<std::string, std::vector<unsigned char>> images;
  std::string variant;
  for (const char* kind : {"points", "compute"}) {
    sb::BackendOptions o = with_renderer(kind, side);
    sb::GlRenderer renderer(o);
    ASSERT_EQ(renderer.point_size(), 1.0f);
    renderer.begin_run(setup);
    sbtest::run_backend(backend, setup, frames, o, &renderer);
    images[kind] = renderer.read_rgb();
    if (renderer.compute()) variant = renderer.atomic64() ? "64-bit atomics" : "32-bit atomics";
  }
  const size_t pixels = size_t(side) * side, differ = differing_pixels(images["points"], images["compute"]);
  const size_t drawn = drawn_pixels(images["points"]);
  std::printf("[ images   ] %s %d^2: %zu of %zu pixels drawn by GL_POINTS, %zu by compute (%s); %zu differ (%.4f%%)\n",
              backend.c_str(), n, drawn, pixels, drawn_pixels(images["compute"]), variant.c_str(), differ,
              100.0 * differ / pixels);
  // The picture is the cloth, not a speck: most nodes on pixels of their own, or most of the
  // pixels the cloth covers drawn.
  EXPECT_GT(drawn, std::min(size_t(n) * n, pixels / 8) / 2);
  EXPECT_LE(differ, pixels / 1000) << backend << " " << n << "^2";
  // Where the 64-bit variant ran (an NVIDIA GPU), the 32-bit one must draw the same picture too.
  if (variant == "64-bit atomics") {
    sb::BackendOptions o = with_renderer("compute", side);
    o.raster_force_32bit = true;
    sb::GlRenderer renderer(o);
    renderer.begin_run(setup);
    sbtest::run_backend(backend, setup, frames, o, &renderer);
    const size_t differ32 = differing_pixels(images["points"], renderer.read_rgb());
    std::printf("[ images   ] %s %d^2: the 32-bit variant differs from GL_POINTS on %zu pixels\n", backend.c_str(), n,
                differ32);
    EXPECT_LE(differ32, pixels / 1000) << backend << " " << n << "^2, 32-bit variant";
  }
}

TEST(GlRenderer, ComputeImageEqualsPointsImageForEveryBackendAt64) {
  SKIP_WITHOUT_GL();
  for (const char* backend : {"cpu_naive", "cpu_omp", "gl_tf", "gl_compute"}) {
    SCOPED_TRACE(backend);
    expect_compute_image_equals_points_image(backend, 64, 40);
  }
}

TEST(GlRenderer, ComputeImageEqualsPointsImageForEveryBackendAt256) {
  SKIP_WITHOUT_GL();
  for (const char* backend : {"cpu_naive", "cpu_omp", "gl_tf", "gl_compute"}) {
    SCOPED_TRACE(backend);
    expect_compute_image_equals_points_image(backend, 256, 12);
  }
}

// n x n nodes for the hidden-point tests: node `front` (if with_front) and node `back` (if with_back)
// on the camera's line of sight through `towards`, at 0.8 and 1.2 of it, every other node behind
// the camera (where no renderer draws). Node 0 is pinned (drawn red), the others are not.
std::vector<float> line_of_sight(sb::dvec3 eye, sb::dvec3 towards, int n, int front, int back, bool with_front,
                                 bool with_back) {
  std::vector<float> xyzw(4 * n * n);
  for (int i = 0; i < n * n; ++i) {
    sb::dvec3 p = eye - towards;
    if (i == front && with_front) p = eye + towards * 0.8;
    if (i == back && with_back) p = eye + towards * 1.2;
    xyzw[4 * i + 0] = float(p.x);
    xyzw[4 * i + 1] = float(p.y);
    xyzw[4 * i + 2] = float(p.z);
    xyzw[4 * i + 3] = i == 0 ? -1.0f : 1.0f;
  }
  return xyzw;
}

// --renderer cuda runs core/raster.hpp's functions in CUDA kernels; here they run on the host
// (rasterise_on_host) over the same state the compute renderer drew, through the camera the
// renderer hands a CUDA backend (raster_view). The images must agree on 99.9% of the pixels
// (ties in depth may go either way; the 32-bit variant's colour comes from the GPU's log2). The
// GPU tests then check the CUDA kernels against this emulation.
void expect_cuda_raster_emulation_equals_compute_image(const std::string& backend, int n, long long frames) {
  const int side = 512;
  sb::RunSetup setup(sbtest::builtin("paper"), n, sb::Integrator::SemiImplicitEuler);
  sb::BackendOptions o = with_renderer("compute", side);
  sb::GlRenderer renderer(o);
  renderer.begin_run(setup);
  const sb::HostState state = sbtest::run_backend(backend, setup, frames, o, &renderer);
  const std::vector<unsigned char> compute = renderer.read_rgb();
  const sb::RasterView view = renderer.raster_view(n);
  ASSERT_EQ(view.width, side);
  ASSERT_EQ(view.height, side);
  const std::vector<float> xyzw = sb::raster_positions(state);
  const std::vector<unsigned char> emulated =
      sb::raster_rgb_rows(sb::rasterise_on_host(view, xyzw.data(), n), view.width, view.height);
  const size_t pixels = size_t(side) * side, differ = differing_pixels(compute, emulated);
  std::printf(
      "[ images   ] %s %d^2: the CUDA rasteriser's host emulation draws %zu pixels, the compute renderer "
      "%zu; %zu differ (%.4f%%)\n",
      backend.c_str(), n, drawn_pixels(emulated), drawn_pixels(compute), differ, 100.0 * differ / pixels);
  EXPECT_GT(drawn_pixels(emulated), std::min(size_t(n) * n, pixels / 8) / 2);
  EXPECT_LE(differ, pixels / 1000) << backend << " " << n << "^2";
}

TEST(GlRenderer, CudaRasterEmulationEqualsComputeImageAt64And256) {
  SKIP_WITHOUT_GL();
  for (const char* backend : {"cpu_naive", "gl_compute"}) {
    SCOPED_TRACE(backend);
    expect_cuda_raster_emulation_equals_compute_image(backend, 64, 40);
    expect_cuda_raster_emulation_equals_compute_image(backend, 256, 12);
  }
}

// The emulation keeps the nearer of two points on one line of sight, whichever has the lower
// index, and draws nothing behind the camera.
TEST(GlRenderer, CudaRasterEmulationHidesAPointBehindAnother) {
  SKIP_WITHOUT_GL();
  sb::GlRenderer renderer(with_renderer("compute", 64));
  const int n = 4;
  sb::RunSetup setup(sbtest::builtin("paper"), n, sb::Integrator::ExplicitEuler);
  renderer.begin_run(setup);
  const sb::RasterView view = renderer.raster_view(n);
  const sb::dvec3 eye = renderer.eye(), towards = setup.layout_centre() - eye;
  auto image = [&](int front, int back, bool with_front, bool with_back) {
    const std::vector<float> xyzw = line_of_sight(eye, towards, n, front, back, with_front, with_back);
    return sb::raster_rgb_rows(sb::rasterise_on_host(view, xyzw.data(), n), view.width, view.height);
  };
  for (auto [front, back] : {std::pair<int, int>{0, 5}, std::pair<int, int>{5, 0}}) {
    SCOPED_TRACE("front node " + std::to_string(front) + ", back node " + std::to_string(back));
    const auto front_alone = image(front, back, true, false), back_alone = image(front, back, false, true);
    const auto both = image(front, back, true, true);
    ASSERT_EQ(drawn_pixels(front_alone), 1u);
    ASSERT_EQ(drawn_pixels(back_alone), 1u);
    ASSERT_NE(differing_pixels(front_alone, back_alone), 0u);
    EXPECT_EQ(differing_pixels(both, front_alone), 0u) << "the point behind shows through";
  }
  EXPECT_EQ(drawn_pixels(image(0, 5, false, false)), 0u) << "a point behind the camera was drawn";
}

// Two points on one line of sight: the nearer one's colour is in the pixel, whichever is drawn
// first, with either renderer (and the compute renderer's 32-bit variant too).
TEST(GlRenderer, APointBehindAnotherIsHiddenInBothRenderers) {
  SKIP_WITHOUT_GL();
  struct Variant {
    const char* renderer;
    bool force_32bit;
  };
  for (Variant v : {Variant{"points", false}, Variant{"compute", false}, Variant{"compute", true}}) {
    SCOPED_TRACE(std::string(v.renderer) + (v.force_32bit ? " (32-bit)" : ""));
    sb::BackendOptions o = with_renderer(v.renderer, 64);
    o.raster_force_32bit = v.force_32bit;
    sb::GlRenderer renderer(o);
    const int n = 4;
    sb::RunSetup setup(sbtest::builtin("paper"), n, sb::Integrator::ExplicitEuler);
    renderer.begin_run(setup);
    const sb::dvec3 eye = renderer.eye(), towards = setup.layout_centre() - eye;
    // Node 0 is pinned (drawn red), node 5 is not: two colours. Every other node lies behind the
    // camera, where neither renderer draws it.
    auto frame = [&](int front, int back, bool with_front, bool with_back) {
      const std::vector<float> xyzw = line_of_sight(eye, towards, n, front, back, with_front, with_back);
      renderer.draw_host_positions(xyzw.data(), n);
      return renderer.read_rgb();
    };
    for (auto [front, back] : {std::pair<int, int>{0, 5}, std::pair<int, int>{5, 0}}) {
      SCOPED_TRACE("front node " + std::to_string(front) + ", back node " + std::to_string(back));
      std::vector<unsigned char> front_alone = frame(front, back, true, false),
                                 back_alone = frame(front, back, false, true);
      std::vector<unsigned char> both = frame(front, back, true, true);
      // Each alone lights pixels (one, or GL_POINTS' square), the same ones, in different colours.
      ASSERT_GT(drawn_pixels(front_alone), 0u);
      ASSERT_EQ(drawn_pixels(front_alone), drawn_pixels(back_alone));
      ASSERT_NE(differing_pixels(front_alone, back_alone), 0u);
      EXPECT_EQ(differing_pixels(both, front_alone), 0u) << "the point behind shows through";
    }
  }
}

TEST(GlRenderer, RunAttributesNameTheRenderer) {
  SKIP_WITHOUT_GL();
  for (const char* kind : {"points", "compute", "cuda"}) {
    sb::GlRenderer renderer(with_renderer(kind, 64));
    auto a = renderer.run_attributes();
    EXPECT_EQ(a["renderer"], kind);
    EXPECT_FALSE(a["renderer_detail"].empty());
  }
  sb::BackendOptions bad = with_renderer("splats", 64);
  EXPECT_THROW(sb::GlRenderer renderer(bad), sb::BackendError);
}

// The driver: --renderer compute runs are stored as <backend>+compute with the renderer recorded.
TEST(GlRenderer, SweepStoresComputeRunsApartAndRecordsTheRenderer) {
  SKIP_WITHOUT_GL();
  std::string dir = sbtest::temp_dir(), out = dir + "/out.h5";
  for (const char* kind : {"points", "compute"}) {
    auto r = sbtest::run_command(sbtest::springbench() +
                                 " run --quiet --backend cpu_naive --integrator verlet --grid 16 "
                                 "--frames 3 --warmup 0 --resolution 64x64 --renderer " +
                                 kind + " --out " + out);
    ASSERT_EQ(r.status, 0) << r.output;
  }
  sb::h5::File f = sb::h5::File::open_read_only(out);
  EXPECT_EQ(f.open_group("runs/cpu_naive/verlet/16").string_attribute("renderer"), "points");
  sb::h5::Location c = f.open_group("runs/cpu_naive+compute/verlet/16");
  EXPECT_EQ(c.string_attribute("renderer"), "compute");
  EXPECT_NE(c.string_attribute("renderer_detail").find("compute rasteriser"), std::string::npos);
}

// The driver's --snapshot: one PNG per run, named after it.
TEST(GlRenderer, SweepWritesOneSnapshotPerRun) {
  SKIP_WITHOUT_GL();
  std::string dir = sbtest::temp_dir();
  auto r = sbtest::run_command(sbtest::springbench() +
                               " run --quiet --backend gl_tf,cpu_naive --integrator verlet --grid 16 --frames 3 "
                               "--warmup 0 --resolution 128x96 --snapshot " +
                               dir + " --out " + dir + "/out.h5");
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* name : {"/gl_tf_verlet_16.png", "/cpu_naive_verlet_16.png"}) {
    Image im = load_png(dir + name);
    EXPECT_EQ(im.width, 128);
    EXPECT_EQ(im.height, 96);
  }
  // A second sweep into another file but the same folder would overwrite the pictures: refused up
  // front in one line, before anything runs, and the first sweep's pictures are as they were.
  std::ifstream before(dir + "/cpu_naive_verlet_16.png", std::ios::binary);
  const std::string first((std::istreambuf_iterator<char>(before)), std::istreambuf_iterator<char>());
  r = sbtest::run_command(sbtest::springbench() +
                          " run --quiet --backend cpu_naive --integrator verlet --grid 16 --frames 3 --warmup 0 "
                          "--resolution 64x64 --snapshot-style mesh --snapshot " +
                          dir + " --out " + dir + "/again.h5");
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("cpu_naive_verlet_16.png exists already (snapshots are never overwritten)"),
            std::string::npos)
      << r.output;
  EXPECT_EQ(std::count(r.output.begin(), r.output.end(), '\n'), 1) << r.output;
  EXPECT_FALSE(std::ifstream(dir + "/again.h5").good());
  std::ifstream after(dir + "/cpu_naive_verlet_16.png", std::ios::binary);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(after)), std::istreambuf_iterator<char>()), first);
}

// ---------------------------------------------------------------------------------------------
// --snapshot-style mesh.

// What a pixel of the mesh picture shows, by its colour: the sphere is grey (blue a little above
// red and green), the ground brown (red > green > blue), the cloth at rest blue (blue well above
// red), the cloth moved far yellow or green (blue below green).
struct Rgb {
  int r, g, b;
};
Rgb pixel_at(const std::vector<unsigned char>& rgb, int width, double x, double y) {
  const size_t i = 3 * (static_cast<size_t>(y) * width + static_cast<size_t>(x));
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}
bool sphere_grey(Rgb c) { return std::abs(c.r - c.g) <= 3 && c.b >= c.r && c.b - c.r <= 12 && c.r > 40; }
bool cloth_at_rest(Rgb c) { return c.b > 2 * c.r && c.b > c.g; }
bool cloth_moved(Rgb c) { return c.b < c.g && c.r > 40; }
std::string text(Rgb c) { return std::to_string(c.r) + "," + std::to_string(c.g) + "," + std::to_string(c.b); }

// The initial drape (a flat cloth above the sphere) and the same cloth moved under the sphere's
// centre: the mesh is a surface (the middle of every cell is drawn, not only its corners), and the
// sphere hides the cloth behind it although the cloth is drawn after it.
TEST(GlRenderer, MeshSnapshotIsASurfaceAndHidesWhatIsBehind) {
  SKIP_WITHOUT_GL();
  sb::BackendOptions o = small_frame();
  sb::GlRenderer renderer(o);
  const int n = 16;
  sb::RunSetup setup(sbtest::builtin("drape"), n, sb::Integrator::ExplicitEuler);
  renderer.begin_run(setup);
  const std::string png = sbtest::temp_dir() + "/mesh.png";
  sb::HostState flat = setup.initial_state();
  const std::string what = renderer.write_mesh_png(png, setup, flat);
  EXPECT_EQ(what,
            "a lit triangle mesh of the final state, 16x16 vertices, the sphere, the ground; drawn once after "
            "the run, not timed");
  std::vector<unsigned char> image = load_png(png).rgb;
  EXPECT_EQ(image, renderer.read_rgb());
  for (int j = 0; j + 1 < n; ++j)
    for (int i = 0; i + 1 < n; ++i) {
      const size_t k = static_cast<size_t>(j) * n + i;
      const sb::dvec3 middle = (flat.x[k] + flat.x[k + 1] + flat.x[k + n] + flat.x[k + n + 1]) * 0.25;
      sb::GlRenderer::ImagePoint p = renderer.world_to_pixel(middle);
      ASSERT_TRUE(p.in_front);
      Rgb c = pixel_at(image, renderer.width(), p.x, p.y);
      EXPECT_TRUE(cloth_at_rest(c)) << "cell " << i << "," << j << ": " << text(c);
    }

  // The cloth 0.3 under the sphere's centre (0, 0.6, 0; radius 0.5): the sphere's point nearest the
  // camera is in front of the cloth, which the ray through it meets behind the sphere.
  const sb::dvec3 centre{0, 0.6, 0};
  sb::HostState under = flat;
  for (auto& x : under.x) x.y = 0.3;
  const sb::dvec3 eye = renderer.eye(),
                  towards_eye = (eye - centre) * (1.0 / std::sqrt(sb::dot(eye - centre, eye - centre)));
  const sb::dvec3 front = centre + towards_eye * 0.5;
  const double t = (0.3 - eye.y) / (front.y - eye.y);  // the ray eye -> front meets y = 0.3 here
  const sb::dvec3 behind = eye + (front - eye) * t;
  ASSERT_GT(t, 1.0);
  ASSERT_LT(std::abs(behind.x), 1.0);  // on the 2 x 2 cloth
  ASSERT_LT(std::abs(behind.z), 1.0);
  renderer.write_mesh_png(png, setup, under);
  sb::GlRenderer::ImagePoint p = renderer.world_to_pixel(front);
  Rgb c = pixel_at(renderer.read_rgb(), renderer.width(), p.x, p.y);
  EXPECT_TRUE(sphere_grey(c)) << "the cloth behind the sphere shows through: " << text(c);
  EXPECT_THROW(renderer.write_mesh_png("/nonexistent-folder/x.png", setup, flat), std::runtime_error);
  // A grid wider than the picture (320 x 240) is sampled to at most 320 vertices a side.
  sb::RunSetup wide(sbtest::builtin("drape"), 401, sb::Integrator::ExplicitEuler);
  renderer.begin_run(wide);
  EXPECT_EQ(renderer.write_mesh_png(png, wide, wide.initial_state()),
            "a lit triangle mesh of the final state, 201x201 vertices (one node in 2 each way, and the last row and "
            "column), the sphere, the ground; drawn once after the run, not timed");
}

// The driver: --snapshot-style mesh on the drape, whose cloth ends lying over the sphere: the
// picture shows cloth, not sphere, where the sphere's top projects, and the run records the style.
TEST(GlRenderer, SweepMeshSnapshotShowsTheDrapeLyingOverTheSphere) {
  SKIP_WITHOUT_GL();
  std::string dir = sbtest::temp_dir(), out = dir + "/out.h5";
  auto r =
      sbtest::run_command(sbtest::springbench() +
                          " run --quiet --scenario drape --backend cpu_naive --integrator semi_implicit_euler "
                          "--grid 24 --frames 100 --warmup 0 --resolution 320x240 --snapshot-style mesh --snapshot " +
                          dir + " --out " + out);
  ASSERT_EQ(r.status, 0) << r.output;
  sb::h5::File f = sb::h5::File::open_read_only(out);
  sb::h5::Location run = f.open_group("runs/cpu_naive/semi_implicit_euler/24");
  EXPECT_EQ(
      run.string_attribute("snapshot_style"),
      "mesh: a lit triangle mesh of the final state, 24x24 vertices, the sphere, the ground; drawn once after the "
      "run, not timed");
  Image im = load_png(dir + "/cpu_naive_semi_implicit_euler_24.png");
  // The same camera as the run's: the renderer's for the same set-up and resolution.
  sb::BackendOptions o = small_frame();
  sb::GlRenderer camera(o);
  sb::RunSetup setup(sbtest::builtin("drape"), 24, sb::Integrator::SemiImplicitEuler);
  camera.begin_run(setup);
  sb::GlRenderer::ImagePoint top = camera.world_to_pixel(sb::dvec3{0, 1.1, 0});
  Rgb c = pixel_at(im.rgb, im.width, top.x, top.y);
  EXPECT_TRUE(cloth_moved(c)) << "the sphere's top is not under the cloth: " << text(c);
  // The default style draws the points as timed, and says so.
  r = sbtest::run_command(sbtest::springbench() +
                          " run --quiet --backend cpu_naive --integrator verlet --grid 16 "
                          "--frames 3 --warmup 0 --resolution 64x64 --snapshot " +
                          dir + " --out " + dir + "/points.h5");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(sb::h5::File::open_read_only(dir + "/points.h5")
                .open_group("runs/cpu_naive/verlet/16")
                .string_attribute("snapshot_style"),
            "points: the last frame as the renderer drew it");
}

}  // namespace

#else

TEST(GlRenderer, NotBuilt) { GTEST_SKIP() << "built without GL (CMake found no EGL, OpenGL or GLEW)"; }

#endif
