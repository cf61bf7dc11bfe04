// The renderer every backend draws through: the grid's points, drawn into an offscreen
// framebuffer object (a surfaceless context has no default framebuffer), with a camera fixed for
// each run. The CPU backends hand it host positions to upload; GL backends hand it their own
// position buffers.
//
// Two ways to draw the same picture (--renderer): `points`, GL_POINTS through the graphics
// pipeline (the paper's, the default), and `compute`, a rasteriser of two compute passes over the
// same buffer: one projects every node with the same camera and keeps the nearest point of each
// pixel with an atomic min, one resolves those pixels into the framebuffer's colour texture.
// One pixel per point, nearest point wins, the same colours (shaders/point_colour.glsl). With
// `cuda` a CUDA backend runs those two passes as CUDA kernels itself (core/raster.hpp), into a
// buffer shared with GL that this renderer copies into its framebuffer before an image is read.
// After a run, a snapshot can instead draw the final state as a lit mesh (write_mesh_png).
#pragma once

#include <GL/glew.h>

#include <array>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "compute_dispatch.hpp"
#include "core/backend.hpp"
#include "gl_util.hpp"

namespace sb {

class GlContext;

// How the compute renderer keeps a pixel's nearest point on a context with these extensions:
// true for one 64-bit atomic min of depth and colour (GL_ARB_gpu_shader_int64 and
// GL_NV_shader_atomic_int64), false for the 32-bit depth-then-index fallback.
bool compute_raster_has_atomic64(const std::function<bool(const std::string&)>& has_extension);

class GlRenderer final : public Renderer {
 public:
  // Makes (or joins) the process's GL context on options.gl_device and a framebuffer of
  // options.resolution_x x options.resolution_y, for options.renderer. Throws BackendError with
  // the reason.
  explicit GlRenderer(const BackendOptions& options);
  ~GlRenderer() override;

  void begin_run(const RunSetup& setup) override;
  // Times the upload (the glBufferSubData call on the host clock, its transfer and the draw with
  // the GL timer) and the draw together.
  double draw_host_positions(const float* xyzw, int n) override;
  double draw_gl_buffer(unsigned buffer, int n, int stride_bytes) override;
  unsigned create_gl_buffer(size_t bytes) override;
  void release_gl_buffer(unsigned buffer) override;
  void write_png(const std::string& path) override;
  std::string write_mesh_png(const std::string& path, const RunSetup& setup, const HostState& state) override;
  RasterView raster_view(int n) const override;
  void use_image_buffer(unsigned buffer, std::function<void()> ready) override;
  std::map<std::string, std::string> run_attributes() const override;

  // Where a world position lands in the image: x to the right and y down from the top-left
  // corner of the image as the PNG stores it, in pixels (pixel (i, j) covers [i, i+1) x [j, j+1)).
  struct ImagePoint {
    double x, y;
    bool in_front;  // in front of the camera's near plane
  };
  ImagePoint world_to_pixel(dvec3 p) const;
  dvec3 eye() const { return eye_; }  // the camera's position in world space
  int width() const { return width_; }
  int height() const { return height_; }
  // GL_POINTS' size in pixels (about 2 at 1024 x 1024); the compute renderer draws 1 pixel.
  float point_size() const { return point_size_; }
  bool compute() const { return compute_; }
  bool atomic64() const { return raster_.atomic64; }  // the compute renderer's variant
  const TimerChoice& timer() const { return timer_choice_; }
  // The last frame, RGB8, rows from the top (as the PNG holds them).
  std::vector<unsigned char> read_rgb() const;
  // --renderer cuda: copies the backend's image buffer (use_image_buffer) into the framebuffer,
  // which write_png does first; nothing without one.
  void present_image_buffer();
  // The clear colour, RGB8: a pixel of any other colour shows something drawn.
  static constexpr std::array<unsigned char, 3> kBackground{20, 22, 28};

 private:
  // The uniforms of point_colour.glsl and the camera, per program.
  struct Uniforms {
    GLint view_projection = -1, nodes_per_side = -1, rest_origin = -1, rest_step_u = -1, rest_step_v = -1,
          displacement_scale = -1, grid_line_every = -1, grid_line_width = -1, image_size = -1, position_stride = -1,
          subpixel_steps = -1, background = -1;
  };
  struct ComputeRaster {
    bool atomic64 = false;
    std::string why_32bit;  // when !atomic64: what the context lacks, or that a test asked for it
    GLuint project = 0, project_index = 0, resolve = 0;  // project_index: the 32-bit variant's second pass
    Uniforms project_uniforms, project_index_uniforms, resolve_uniforms;
    GLuint depth = 0, index = 0;  // per-pixel buffers: the 64-bit values in `depth` alone, or depth and index
    ComputeLimits limits;         // the projection pass's dispatch must fit them
  };

  void draw(GLuint buffer, int n, int stride_bytes);
  // Binds the framebuffer, clears colour and depth, and turns the depth test on.
  void begin_depth_tested_frame() const;
  void draw_points(GLuint buffer, int n, int stride_bytes);
  void draw_compute(GLuint buffer, int n, int stride_bytes);
  void create_compute_raster();
  Uniforms uniforms_of(GLuint program) const;
  void set_uniforms(const Uniforms& u, int n, int stride_bytes) const;
  GLuint render_vao(GLuint buffer, int stride_bytes);
  void forget_vaos_of(GLuint buffer);

  GlContext& context_;
  int width_, height_;
  float point_size_;
  bool compute_ = false;
  bool cuda_raster_ = false;
  GLuint image_buffer_ = 0;  // --renderer cuda: the backend's, with what orders its writes first
  std::function<void()> image_ready_;
  float subpixel_steps_ = 256;                       // 2^GL_SUBPIXEL_BITS
  GLuint framebuffer_ = 0, colour_ = 0, depth_ = 0;  // colour_: a texture, so that a compute pass can write it
  GLuint program_ = 0;
  Uniforms points_uniforms_;
  GLuint mesh_program_ = 0;  // made at the first mesh snapshot
  Uniforms mesh_uniforms_;
  ComputeRaster raster_;
  GLuint upload_buffer_ = 0;
  size_t upload_bytes_ = 0;
  // One render VAO per position buffer drawn from (a GL backend's ping-pong pair gives two),
  // made on first use; forgotten at begin_run, when the backends of the last run are gone.
  std::map<std::pair<GLuint, int>, GLuint> vaos_;
  std::vector<GLuint> owned_buffers_;
  std::array<double, 16> view_projection_{};  // column-major, as GL takes it
  dvec3 eye_{0, 0, 1};
  // The initial layout, for point_colour.glsl: node 0's position and the steps along the grid.
  std::array<float, 3> rest_origin_{}, rest_step_u_{}, rest_step_v_{};
  float displacement_scale_ = 1;
  bool drawn_ = false;
  TimerChoice timer_choice_;  // picked once the framebuffer exists, by timing draws into it
  std::unique_ptr<GlTimer> timer_;
};

}  // namespace sb
