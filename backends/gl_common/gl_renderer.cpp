#include "gl_renderer.hpp"

#include <algorithm>
#include <cmath>

#include "backends/registry_entries.hpp"
#include "gl_context.hpp"
#include "png_writer.hpp"

namespace sb {

namespace {

using Mat4 = std::array<double, 16>;  // column-major

Mat4 multiply(const Mat4& a, const Mat4& b) {
  Mat4 r{};
  for (int c = 0; c < 4; ++c)
    for (int row = 0; row < 4; ++row) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += a[k * 4 + row] * b[c * 4 + k];
      r[c * 4 + row] = s;
    }
  return r;
}

dvec3 normalized(dvec3 v) { return v * (1.0 / std::sqrt(dot(v, v))); }
dvec3 cross(dvec3 a, dvec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }

Mat4 look_at(dvec3 eye, dvec3 target, dvec3 up) {
  dvec3 f = normalized(target - eye);
  dvec3 s = normalized(cross(f, up));
  dvec3 u = cross(s, f);
  return {s.x, u.x, -f.x, 0, s.y, u.y, -f.y, 0, s.z, u.z, -f.z, 0, -dot(s, eye), -dot(u, eye), dot(f, eye), 1};
}

Mat4 perspective(double fovy, double aspect, double near, double far) {
  double t = 1.0 / std::tan(fovy / 2);
  Mat4 m{};
  m[0] = t / aspect;
  m[5] = t;
  m[10] = (far + near) / (near - far);
  m[11] = -1;
  m[14] = 2 * far * near / (near - far);
  return m;
}

// The draw the renderer's timer is chosen by: a grid of points over the whole framebuffer.
constexpr int kTimerProbeSide = 256;

}  // namespace

GlRenderer::GlRenderer(const BackendOptions& options)
    : context_(GlContext::acquire(options.gl_device)), width_(options.resolution_x), height_(options.resolution_y) {
  GLint max_size = 0, max_viewport[2] = {0, 0};
  glGetIntegerv(GL_MAX_RENDERBUFFER_SIZE, &max_size);
  glGetIntegerv(GL_MAX_VIEWPORT_DIMS, max_viewport);
  int limit_x = std::min(max_size, max_viewport[0]), limit_y = std::min(max_size, max_viewport[1]);
  if (width_ < 1 || height_ < 1 || width_ > limit_x || height_ > limit_y)
    throw BackendError("--resolution " + std::to_string(width_) + "x" + std::to_string(height_) +
                       " is beyond this driver's framebuffer limit " + std::to_string(limit_x) + "x" +
                       std::to_string(limit_y));
  // Points of about 2 pixels at the default 1024 x 1024, whatever the resolution.
  point_size_ = static_cast<float>(std::max(1, static_cast<int>(std::lround(std::min(width_, height_) / 512.0))));

  glGenRenderbuffers(1, &colour_);
  glBindRenderbuffer(GL_RENDERBUFFER, colour_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_RGBA8, width_, height_);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width_, height_);
  glBindRenderbuffer(GL_RENDERBUFFER, 0);
  glGenFramebuffers(1, &framebuffer_);
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, colour_);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  check_gl("creating the " + std::to_string(width_) + "x" + std::to_string(height_) + " framebuffer");
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw BackendError("the offscreen framebuffer is incomplete (status 0x" + std::to_string(status) + ")");

  program_ = link_program("points", {compile_shader_files(GL_VERTEX_SHADER, {"points.vert"}),
                                     compile_shader_files(GL_FRAGMENT_SHADER, {"points.frag"})});
  view_projection_location_ = uniform_location(program_, "view_projection");
  nodes_per_side_location_ = uniform_location(program_, "nodes_per_side");

  // Identity camera until begin_run; the probe's points are laid out in clip space.
  for (int i = 0; i < 4; ++i) view_projection_[i * 5] = 1;
  std::vector<float> probe(4 * kTimerProbeSide * kTimerProbeSide);
  for (int j = 0; j < kTimerProbeSide; ++j)
    for (int i = 0; i < kTimerProbeSide; ++i) {
      float* p = &probe[4 * (j * kTimerProbeSide + i)];
      p[0] = -0.99f + 1.98f * i / (kTimerProbeSide - 1);
      p[1] = -0.99f + 1.98f * j / (kTimerProbeSide - 1);
      p[2] = 0;
      p[3] = 1;
    }
  GLuint probe_buffer = create_gl_buffer(probe.size() * sizeof(float));
  glBindBuffer(GL_ARRAY_BUFFER, probe_buffer);
  glBufferSubData(GL_ARRAY_BUFFER, 0, probe.size() * sizeof(float), probe.data());
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  timer_choice_ = pick_timer([&] { draw_points(probe_buffer, kTimerProbeSide, 16); });
  timer_ = std::make_unique<GlTimer>(timer_choice_.kind);
  release_gl_buffer(probe_buffer);
  drawn_ = false;
  check_gl("creating the renderer");
}

GlRenderer::~GlRenderer() {
  for (const auto& [key, vao] : vaos_) glDeleteVertexArrays(1, &vao);
  for (GLuint b : owned_buffers_) glDeleteBuffers(1, &b);
  if (upload_buffer_) glDeleteBuffers(1, &upload_buffer_);
  if (program_) glDeleteProgram(program_);
  glDeleteFramebuffers(1, &framebuffer_);
  glDeleteRenderbuffers(1, &colour_);
  glDeleteRenderbuffers(1, &depth_);
  timer_.reset();
  while (glGetError() != GL_NO_ERROR) {
    // nothing to report from a destructor
  }
}

void GlRenderer::begin_run(const RunSetup& setup) {
  for (const auto& [key, vao] : vaos_) glDeleteVertexArrays(1, &vao);
  vaos_.clear();
  drawn_ = false;

  // A fixed camera that sees a sphere of one layout extent around the layout, centred a quarter
  // extent below it (cloth hangs and falls), from the front and above.
  const double radius = setup.extent();
  const dvec3 target = setup.layout_centre() - dvec3{0, 0.25 * radius, 0};
  const dvec3 view_direction = normalized(dvec3{0, 0.7, 1.0});  // from the target towards the eye
  const double fovy = 40.0 * M_PI / 180.0;
  const double aspect = double(width_) / height_;
  const double half_angle = std::min(fovy / 2, std::atan(std::tan(fovy / 2) * aspect));
  const double distance = radius / std::sin(half_angle);
  const dvec3 eye = target + view_direction * distance;
  const double near = std::max(distance - 3 * radius, 0.01 * distance), far = distance + 3 * radius;
  view_projection_ = multiply(perspective(fovy, aspect, near, far), look_at(eye, target, dvec3{0, 1, 0}));
}

GlRenderer::ImagePoint GlRenderer::world_to_pixel(dvec3 p) const {
  const Mat4& m = view_projection_;
  double clip[4];
  for (int row = 0; row < 4; ++row) clip[row] = m[row] * p.x + m[4 + row] * p.y + m[8 + row] * p.z + m[12 + row];
  ImagePoint out{0, 0, clip[3] > 0 && clip[2] > -clip[3]};
  double window_x = (clip[0] / clip[3] * 0.5 + 0.5) * width_;
  double window_y = (clip[1] / clip[3] * 0.5 + 0.5) * height_;
  out.x = window_x;
  out.y = height_ - window_y;  // GL's rows go up from the bottom, the PNG's down from the top
  return out;
}

GLuint GlRenderer::render_vao(GLuint buffer, int stride_bytes) {
  auto key = std::make_pair(buffer, stride_bytes);
  auto it = vaos_.find(key);
  if (it != vaos_.end()) return it->second;
  GLuint vao = 0;
  glGenVertexArrays(1, &vao);
  glBindVertexArray(vao);
  glBindBuffer(GL_ARRAY_BUFFER, buffer);
  glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, stride_bytes, nullptr);
  glEnableVertexAttribArray(0);
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  vaos_[key] = vao;
  return vao;
}

void GlRenderer::forget_vaos_of(GLuint buffer) {
  for (auto it = vaos_.begin(); it != vaos_.end();) {
    if (it->first.first == buffer) {
      glDeleteVertexArrays(1, &it->second);
      it = vaos_.erase(it);
    } else {
      ++it;
    }
  }
}

void GlRenderer::draw_points(GLuint buffer, int n, int stride_bytes) {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glViewport(0, 0, width_, height_);
  glClearColor(kBackground[0] / 255.0f, kBackground[1] / 255.0f, kBackground[2] / 255.0f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glUseProgram(program_);
  float vp[16];
  for (int i = 0; i < 16; ++i) vp[i] = static_cast<float>(view_projection_[i]);
  glUniformMatrix4fv(view_projection_location_, 1, GL_FALSE, vp);
  glUniform1i(nodes_per_side_location_, n);
  glPointSize(point_size_);
  glBindVertexArray(render_vao(buffer, stride_bytes));
  glDrawArrays(GL_POINTS, 0, n * n);
  glBindVertexArray(0);
  glUseProgram(0);
  drawn_ = true;
}

double GlRenderer::draw_host_positions(const float* xyzw, int n) {
  const size_t bytes = 4 * sizeof(float) * static_cast<size_t>(n) * n;
  if (bytes != upload_bytes_) {
    if (!upload_buffer_) glGenBuffers(1, &upload_buffer_);
    forget_vaos_of(upload_buffer_);
    glBindBuffer(GL_ARRAY_BUFFER, upload_buffer_);
    glBufferData(GL_ARRAY_BUFFER, bytes, nullptr, GL_STREAM_DRAW);
    upload_bytes_ = bytes;
    check_gl("allocating the renderer's upload buffer");
  }
  timer_->begin();
  double host_start = host_now_ms();
  glBindBuffer(GL_ARRAY_BUFFER, upload_buffer_);
  glBufferSubData(GL_ARRAY_BUFFER, 0, bytes, xyzw);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  double upload_call_ms = host_now_ms() - host_start;
  draw_points(upload_buffer_, n, 4 * sizeof(float));
  double ms = timer_->end_ms();
  check_gl("uploading and drawing the grid's points");
  // The query sees the GPU's side of the upload and the draw; the host's copy in the call is added.
  return timer_->kind() == GlTimerKind::TimeElapsedQuery ? ms + upload_call_ms : ms;
}

double GlRenderer::draw_gl_buffer(unsigned buffer, int n, int stride_bytes) {
  timer_->begin();
  draw_points(buffer, n, stride_bytes);
  double ms = timer_->end_ms();
  check_gl("drawing the grid's points");
  return ms;
}

unsigned GlRenderer::create_gl_buffer(size_t bytes) {
  GLuint buffer = 0;
  glGenBuffers(1, &buffer);
  glBindBuffer(GL_ARRAY_BUFFER, buffer);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(bytes), nullptr, GL_DYNAMIC_DRAW);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  check_gl("allocating a " + format_bytes(double(bytes)) + " GL buffer for a backend");
  owned_buffers_.push_back(buffer);
  return buffer;
}

void GlRenderer::release_gl_buffer(unsigned buffer) {
  auto it = std::find(owned_buffers_.begin(), owned_buffers_.end(), buffer);
  if (it == owned_buffers_.end()) return;
  forget_vaos_of(buffer);
  glDeleteBuffers(1, &buffer);
  owned_buffers_.erase(it);
}

std::vector<unsigned char> GlRenderer::read_rgb() const {
  std::vector<unsigned char> bottom_up(static_cast<size_t>(width_) * height_ * 3);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, framebuffer_);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGB, GL_UNSIGNED_BYTE, bottom_up.data());
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  check_gl("reading the framebuffer");
  std::vector<unsigned char> rows(bottom_up.size());
  const size_t row_bytes = static_cast<size_t>(width_) * 3;
  for (int y = 0; y < height_; ++y)
    std::copy_n(&bottom_up[(height_ - 1 - y) * row_bytes], row_bytes, &rows[y * row_bytes]);
  return rows;
}

void GlRenderer::write_png(const std::string& path) {
  if (!drawn_) throw std::runtime_error("write_png " + path + ": no frame was drawn in this run");
  write_png_rgb(path, width_, height_, read_rgb());
}

std::unique_ptr<Renderer> create_renderer(const BackendOptions& options) {
  return std::make_unique<GlRenderer>(options);
}

}  // namespace sb
