// The renderer every backend draws through: the grid's points, drawn into an offscreen
// framebuffer object (a surfaceless context has no default framebuffer), with a camera fixed for
// each run. The CPU backends hand it host positions to upload; GL backends hand it their own
// position buffers.
#pragma once

#include <GL/glew.h>

#include <array>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "core/backend.hpp"
#include "gl_util.hpp"

namespace sb {

class GlContext;

class GlRenderer final : public Renderer {
 public:
  // Makes (or joins) the process's GL context on options.gl_device and a framebuffer of
  // options.resolution_x x options.resolution_y. Throws BackendError with the reason.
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

  // Where a world position lands in the image: x to the right and y down from the top-left
  // corner of the image as the PNG stores it, in pixels (pixel (i, j) covers [i, i+1) x [j, j+1)).
  struct ImagePoint {
    double x, y;
    bool in_front;  // in front of the camera's near plane
  };
  ImagePoint world_to_pixel(dvec3 p) const;
  int width() const { return width_; }
  int height() const { return height_; }
  float point_size() const { return point_size_; }
  const TimerChoice& timer() const { return timer_choice_; }
  // The last frame, RGB8, rows from the top (as the PNG holds them).
  std::vector<unsigned char> read_rgb() const;
  // The clear colour, RGB8: a pixel of any other colour shows something drawn.
  static constexpr std::array<unsigned char, 3> kBackground{20, 22, 28};

 private:
  void draw_points(GLuint buffer, int n, int stride_bytes);
  GLuint render_vao(GLuint buffer, int stride_bytes);
  void forget_vaos_of(GLuint buffer);

  GlContext& context_;
  int width_, height_;
  float point_size_;
  GLuint framebuffer_ = 0, colour_ = 0, depth_ = 0;
  GLuint program_ = 0;
  GLint view_projection_location_ = -1, nodes_per_side_location_ = -1;
  GLuint upload_buffer_ = 0;
  size_t upload_bytes_ = 0;
  // One render VAO per position buffer drawn from (a GL backend's ping-pong pair gives two),
  // made on first use; forgotten at begin_run, when the backends of the last run are gone.
  std::map<std::pair<GLuint, int>, GLuint> vaos_;
  std::vector<GLuint> owned_buffers_;
  std::array<double, 16> view_projection_{};  // column-major, as GL takes it
  bool drawn_ = false;
  TimerChoice timer_choice_;         // picked once the framebuffer exists, by timing draws into it
  std::unique_ptr<GlTimer> timer_;
};

}  // namespace sb
