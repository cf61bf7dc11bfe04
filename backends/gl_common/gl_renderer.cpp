#include "gl_renderer.hpp"

#include <algorithm>
#include <cmath>

#include "core/environment.hpp"
#include "gl_context.hpp"
#include "mesh_geometry.hpp"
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

// point_colour.glsl's darker rows and columns: about 16 lines across the grid, each about a 256th
// of it wide; none on small grids.
struct GridLines {
  int every, width;
};
GridLines grid_lines(int n) {
  const int every = n >= 32 ? n / 16 : 0;
  return {every, std::max(1, every / 16)};
}

// The draw the renderer's timer is chosen by: a grid of points over the whole framebuffer.
constexpr int kTimerProbeSide = 256;

// The compute renderer's work groups: nodes per group of the projection pass; the resolve pass
// runs 16 x 16 pixels per group (raster_resolve.comp).
constexpr int kProjectGroup = 256;
constexpr int kResolveTile = 16;

// The mesh snapshot's colliders and light (from above, towards the camera's side).
constexpr float kSphereColour[3] = {0.72f, 0.72f, 0.76f};
constexpr float kGroundColour[3] = {0.45f, 0.41f, 0.36f};
constexpr float kClothSolidColour[3] = {0, 0, 0};  // unused: the cloth's vertices take point_colour's
constexpr double kGroundHalfWidthInExtents = 1.5;
// The colliders are drawn a little inside their surfaces: the cloth lies on them (the collision
// puts nodes exactly on the surface, and a triangle between two nodes on the sphere is a chord,
// inside it), so drawn true to size they would cover it in depth.
constexpr double kSphereDrawnRadius = 0.985;  // of the radius
constexpr double kGroundDrawnBelowInExtents = 0.002;
constexpr int kSphereRings = 48, kSphereSegments = 96;
const dvec3 kLightDirection{0.3, 1.0, 0.5};

// point_colour.glsl's ramp runs from a node at rest to one this many layout extents away.
constexpr double kDisplacementScale = 0.125;

std::vector<NamedGlFunction> compute_raster_functions() {
  return {SB_GL_FUNCTION(glDispatchCompute),  SB_GL_FUNCTION(glMemoryBarrier), SB_GL_FUNCTION(glBindBufferBase),
          SB_GL_FUNCTION(glBindImageTexture), SB_GL_FUNCTION(glTexStorage2D),  SB_GL_FUNCTION(glClearBufferData),
          SB_GL_FUNCTION(glGetIntegeri_v),    SB_GL_FUNCTION(glGetInteger64v)};
}

}  // namespace

bool compute_raster_has_atomic64(const std::function<bool(const std::string&)>& has_extension) {
  return has_extension("GL_ARB_gpu_shader_int64") && has_extension("GL_NV_shader_atomic_int64");
}

GlRenderer::GlRenderer(const BackendOptions& options)
    : context_(GlContext::acquire(options.gl_device)), width_(options.resolution_x), height_(options.resolution_y) {
  if (std::string why = renderer_name_problem(options.renderer); !why.empty()) throw BackendError(why);
  compute_ = options.renderer == "compute";
  cuda_raster_ = options.renderer == "cuda";
  GLint subpixel_bits = 0;
  glGetIntegerv(GL_SUBPIXEL_BITS, &subpixel_bits);
  subpixel_steps_ = static_cast<float>(1 << std::clamp(subpixel_bits, 0, 16));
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

  // The colour target is a texture: the compute renderer's resolve pass writes it as an image.
  glGenTextures(1, &colour_);
  glBindTexture(GL_TEXTURE_2D, colour_);
  glTexStorage2D(GL_TEXTURE_2D, 1, GL_RGBA8, width_, height_);
  glBindTexture(GL_TEXTURE_2D, 0);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width_, height_);
  glBindRenderbuffer(GL_RENDERBUFFER, 0);
  glGenFramebuffers(1, &framebuffer_);
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, colour_, 0);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  GLenum status = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  check_gl("creating the " + std::to_string(width_) + "x" + std::to_string(height_) + " framebuffer");
  if (status != GL_FRAMEBUFFER_COMPLETE)
    throw BackendError("the offscreen framebuffer is incomplete (status 0x" + std::to_string(status) + ")");

  program_ = link_program("points", {compile_shader_files(GL_VERTEX_SHADER, {"point_colour.glsl", "points.vert"}),
                                     compile_shader_files(GL_FRAGMENT_SHADER, {"points.frag"})});
  points_uniforms_ = uniforms_of(program_);
  if (compute_) {
    const bool available = compute_raster_has_atomic64([&](const std::string& e) { return context_.has_extension(e); });
    raster_.atomic64 = available && !options.raster_force_32bit;
    if (!available) {
      for (const char* e : {"GL_ARB_gpu_shader_int64", "GL_NV_shader_atomic_int64"})
        if (!context_.has_extension(e))
          raster_.why_32bit += (raster_.why_32bit.empty() ? "this context lacks " : ", ") + std::string(e);
    } else if (!raster_.atomic64) {
      raster_.why_32bit = "64-bit atomics available but the 32-bit variant was asked for";
    }
    create_compute_raster();
  }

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
  timer_choice_ = pick_timer([&] { draw(probe_buffer, kTimerProbeSide, 16); });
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
  if (mesh_program_) glDeleteProgram(mesh_program_);
  for (GLuint p : {raster_.project, raster_.project_index, raster_.resolve})
    if (p) glDeleteProgram(p);
  for (GLuint b : {raster_.depth, raster_.index})
    if (b) glDeleteBuffers(1, &b);
  glDeleteFramebuffers(1, &framebuffer_);
  glDeleteTextures(1, &colour_);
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
  image_buffer_ = 0;
  image_ready_ = nullptr;

  // A fixed camera that sees a sphere of one layout extent around the layout, centred a quarter
  // extent below it (cloth hangs and falls), from above, in front and to the side: obliquely, so
  // that a sag or a fold changes the picture (a view along an axis flattens it).
  const double radius = setup.extent();
  const dvec3 target = setup.layout_centre() - dvec3{0, 0.25 * radius, 0};
  const dvec3 view_direction = normalized(dvec3{0.6, 0.5, 1.0});  // from the target towards the eye
  const double fovy = 40.0 * M_PI / 180.0;
  const double aspect = double(width_) / height_;
  const double half_angle = std::min(fovy / 2, std::atan(std::tan(fovy / 2) * aspect));
  const double distance = radius / std::sin(half_angle);
  eye_ = target + view_direction * distance;
  const double near = std::max(distance - 3 * radius, 0.01 * distance), far = distance + 3 * radius;
  view_projection_ = multiply(perspective(fovy, aspect, near, far), look_at(eye_, target, dvec3{0, 1, 0}));

  // The initial layout, for colouring each node by how far it has moved from its place in it.
  const HostState& s0 = setup.initial_state();
  const int n = setup.n();
  auto to_float = [](dvec3 v) { return std::array<float, 3>{float(v.x), float(v.y), float(v.z)}; };
  rest_origin_ = to_float(s0.x[0]);
  rest_step_u_ = to_float(s0.x[1] - s0.x[0]);
  rest_step_v_ = to_float(s0.x[static_cast<size_t>(n)] - s0.x[0]);
  displacement_scale_ = static_cast<float>(kDisplacementScale * radius);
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

GlRenderer::Uniforms GlRenderer::uniforms_of(GLuint program) const {
  Uniforms u;
  u.view_projection = uniform_location(program, "view_projection");
  u.nodes_per_side = uniform_location(program, "nodes_per_side");
  u.rest_origin = uniform_location(program, "rest_origin");
  u.rest_step_u = uniform_location(program, "rest_step_u");
  u.rest_step_v = uniform_location(program, "rest_step_v");
  u.displacement_scale = uniform_location(program, "displacement_scale");
  u.grid_line_every = uniform_location(program, "grid_line_every");
  u.grid_line_width = uniform_location(program, "grid_line_width");
  u.image_size = uniform_location(program, "image_size");
  u.position_stride = uniform_location(program, "position_stride");
  u.subpixel_steps = uniform_location(program, "subpixel_steps");
  u.background = uniform_location(program, "background");
  return u;
}

// For the program in use. Uniforms a program does not have are at -1, which GL ignores.
void GlRenderer::set_uniforms(const Uniforms& u, int n, int stride_bytes) const {
  float vp[16];
  for (int i = 0; i < 16; ++i) vp[i] = static_cast<float>(view_projection_[i]);
  glUniformMatrix4fv(u.view_projection, 1, GL_FALSE, vp);
  glUniform1i(u.nodes_per_side, n);
  glUniform3fv(u.rest_origin, 1, rest_origin_.data());
  glUniform3fv(u.rest_step_u, 1, rest_step_u_.data());
  glUniform3fv(u.rest_step_v, 1, rest_step_v_.data());
  glUniform1f(u.displacement_scale, displacement_scale_);
  const GridLines lines = grid_lines(n);
  glUniform1i(u.grid_line_every, lines.every);
  glUniform1i(u.grid_line_width, lines.width);
  glUniform2i(u.image_size, width_, height_);
  glUniform1i(u.position_stride, stride_bytes / 16);
  glUniform1f(u.subpixel_steps, subpixel_steps_);
  glUniform3f(u.background, kBackground[0] / 255.0f, kBackground[1] / 255.0f, kBackground[2] / 255.0f);
}

void GlRenderer::draw(GLuint buffer, int n, int stride_bytes) {
  if (compute_)
    draw_compute(buffer, n, stride_bytes);
  else
    draw_points(buffer, n, stride_bytes);
  drawn_ = true;
}

void GlRenderer::begin_depth_tested_frame() const {
  glBindFramebuffer(GL_FRAMEBUFFER, framebuffer_);
  glViewport(0, 0, width_, height_);
  glClearColor(kBackground[0] / 255.0f, kBackground[1] / 255.0f, kBackground[2] / 255.0f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
}

void GlRenderer::draw_points(GLuint buffer, int n, int stride_bytes) {
  begin_depth_tested_frame();
  glUseProgram(program_);
  set_uniforms(points_uniforms_, n, stride_bytes);
  glPointSize(point_size_);
  glBindVertexArray(render_vao(buffer, stride_bytes));
  glDrawArrays(GL_POINTS, 0, n * n);
  glBindVertexArray(0);
  glUseProgram(0);
}

void GlRenderer::create_compute_raster() {
  if (context_.major_version() < 4 || (context_.major_version() == 4 && context_.minor_version() < 3))
    throw BackendError("--renderer compute needs OpenGL 4.3 (compute shaders); this context is OpenGL " +
                       std::to_string(context_.major_version()) + "." + std::to_string(context_.minor_version()));
  require_gl_functions("--renderer compute", compute_raster_functions());
  raster_.limits = compute_limits();

  const std::string variant = raster_.atomic64
                                  ? "#extension GL_ARB_gpu_shader_int64 : require\n"
                                    "#extension GL_NV_shader_atomic_int64 : require\n#define RASTER_ATOMIC64 1\n"
                                  : "";
  const std::string group = "#define WORKGROUP_SIZE " + std::to_string(kProjectGroup) + "\n";
  // GLSL 4.50 where the context has it: glslang, for one, knows the 64-bit atomics from 4.50 on.
  const bool glsl450 = context_.major_version() > 4 || context_.minor_version() >= 5;
  auto program = [&](const std::string& name, const std::string& file, const std::string& defines) {
    return link_program(name,
                        {compile_shader_files(GL_COMPUTE_SHADER, {"point_colour.glsl", "raster_common.glsl", file},
                                              variant + defines, glsl450 ? "450 core" : "430 core")});
  };
  if (raster_.atomic64) {
    raster_.project = program("raster_project", "raster_project.comp", group);
  } else {
    raster_.project = program("raster_project (depth pass)", "raster_project.comp", group + "#define DEPTH_PASS 1\n");
    raster_.project_index =
        program("raster_project (index pass)", "raster_project.comp", group + "#define INDEX_PASS 1\n");
    raster_.project_index_uniforms = uniforms_of(raster_.project_index);
  }
  raster_.resolve = program("raster_resolve", "raster_resolve.comp", "");
  raster_.project_uniforms = uniforms_of(raster_.project);
  raster_.resolve_uniforms = uniforms_of(raster_.resolve);

  // The per-pixel buffers start empty (all bits set); each resolve leaves them so.
  const size_t pixels = static_cast<size_t>(width_) * height_;
  const GLuint empty = 0xFFFFFFFFu;
  for (GLuint* b : {&raster_.depth, &raster_.index}) {
    glGenBuffers(1, b);
    glBindBuffer(GL_SHADER_STORAGE_BUFFER, *b);
    glBufferData(GL_SHADER_STORAGE_BUFFER,
                 static_cast<GLsizeiptr>(pixels * sizeof(GLuint) * (raster_.atomic64 ? 2 : 1)), nullptr,
                 GL_DYNAMIC_COPY);
    glClearBufferData(GL_SHADER_STORAGE_BUFFER, GL_R32UI, GL_RED_INTEGER, GL_UNSIGNED_INT, &empty);
    if (raster_.atomic64) break;  // one buffer of 64-bit values
  }
  glBindBuffer(GL_SHADER_STORAGE_BUFFER, 0);
  check_gl("creating the compute renderer's " + std::to_string(width_) + "x" + std::to_string(height_) +
           " per-pixel buffers");
}

void GlRenderer::draw_compute(GLuint buffer, int n, int stride_bytes) {
  if (stride_bytes % 16 != 0)
    throw BackendError("--renderer compute reads positions as vec4s: a stride of " + std::to_string(stride_bytes) +
                       " bytes is not a multiple of 16");
  GlWorkgroup group;
  group.x = kProjectGroup;
  const DispatchShape nodes = gl_compute_dispatch_shape(n, group, raster_.limits);
  if (!nodes.problem.empty()) throw BackendError("--renderer compute: " + nodes.problem);
  // Positions a backend wrote with shader stores (gl_compute) must be visible to these reads.
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 0, buffer);
  glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 1, raster_.depth);
  if (raster_.index) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, 2, raster_.index);
  for (GLuint p : {raster_.project, raster_.project_index}) {
    if (!p) continue;
    glUseProgram(p);
    set_uniforms(p == raster_.project ? raster_.project_uniforms : raster_.project_index_uniforms, n, stride_bytes);
    glDispatchCompute(static_cast<GLuint>(nodes.x), static_cast<GLuint>(nodes.y), 1);
    glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT);
  }
  glUseProgram(raster_.resolve);
  set_uniforms(raster_.resolve_uniforms, n, stride_bytes);
  glBindImageTexture(0, colour_, 0, GL_FALSE, 0, GL_WRITE_ONLY, GL_RGBA8);
  glDispatchCompute(static_cast<GLuint>((width_ + kResolveTile - 1) / kResolveTile),
                    static_cast<GLuint>((height_ + kResolveTile - 1) / kResolveTile), 1);
  // The next frame's projection reads the emptied pixels; read-back and snapshots read the texture.
  glMemoryBarrier(GL_SHADER_STORAGE_BARRIER_BIT | GL_FRAMEBUFFER_BARRIER_BIT | GL_TEXTURE_UPDATE_BARRIER_BIT |
                  GL_TEXTURE_FETCH_BARRIER_BIT);
  glUseProgram(0);
  for (GLuint binding : {0u, 1u, 2u}) glBindBufferBase(GL_SHADER_STORAGE_BUFFER, binding, 0);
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
  draw(upload_buffer_, n, 4 * sizeof(float));
  double ms = timer_->end_ms();
  check_gl("uploading and drawing the grid's points");
  // The query sees the GPU's side of the upload and the draw; the host's copy in the call is added.
  return timer_->kind() == GlTimerKind::TimeElapsedQuery ? ms + upload_call_ms : ms;
}

double GlRenderer::draw_gl_buffer(unsigned buffer, int n, int stride_bytes) {
  timer_->begin();
  draw(buffer, n, stride_bytes);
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
  forget_vaos_of(buffer);
  auto it = std::find(owned_buffers_.begin(), owned_buffers_.end(), buffer);
  if (it == owned_buffers_.end()) return;  // a backend's own buffer: forgotten here, deleted by its owner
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

RasterView GlRenderer::raster_view(int n) const {
  RasterView v;
  for (int i = 0; i < 16; ++i) v.view_projection[i] = static_cast<float>(view_projection_[i]);
  v.width = width_;
  v.height = height_;
  v.subpixel_steps = subpixel_steps_;
  v.subpixel_step = 1.0f / subpixel_steps_;  // exact: subpixel_steps_ is a power of two
  v.nodes_per_side = n;
  for (int k = 0; k < 3; ++k) {
    v.rest_origin[k] = rest_origin_[k];
    v.rest_step_u[k] = rest_step_u_[k];
    v.rest_step_v[k] = rest_step_v_[k];
  }
  v.displacement_scale = displacement_scale_;
  const GridLines lines = grid_lines(n);
  v.grid_line_every = lines.every;
  v.grid_line_width = lines.width;
  v.background = raster_pack(kBackground[0] / 255.0f, kBackground[1] / 255.0f, kBackground[2] / 255.0f);
  return v;
}

void GlRenderer::use_image_buffer(unsigned buffer, std::function<void()> ready) {
  image_buffer_ = buffer;
  image_ready_ = buffer ? std::move(ready) : nullptr;
}

void GlRenderer::present_image_buffer() {
  if (!image_buffer_) return;
  if (image_ready_) image_ready_();
  glBindBuffer(GL_PIXEL_UNPACK_BUFFER, image_buffer_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
  glBindTexture(GL_TEXTURE_2D, colour_);
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, width_, height_, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
  glBindTexture(GL_TEXTURE_2D, 0);
  glBindBuffer(GL_PIXEL_UNPACK_BUFFER, 0);
  check_gl("copying the CUDA rasteriser's image into the framebuffer");
  drawn_ = true;
}

void GlRenderer::write_png(const std::string& path) {
  present_image_buffer();
  if (!drawn_) throw std::runtime_error("write_png " + path + ": no frame was drawn in this run");
  write_png_rgb(path, width_, height_, read_rgb());
}

std::string GlRenderer::write_mesh_png(const std::string& path, const RunSetup& setup, const HostState& state) {
  if (!mesh_program_) {
    mesh_program_ = link_program("mesh", {compile_shader_files(GL_VERTEX_SHADER, {"point_colour.glsl", "mesh.vert"}),
                                          compile_shader_files(GL_FRAGMENT_SHADER, {"mesh.frag"})});
    mesh_uniforms_ = uniforms_of(mesh_program_);
  }
  struct Part {
    MeshGeometry mesh;
    const float* colour;
  };
  std::vector<Part> parts;
  const ModelParams<double>& p = setup.base_params();
  if (p.ground_enabled)
    parts.push_back({ground_mesh(setup.layout_centre(), p.ground_y - kGroundDrawnBelowInExtents * setup.extent(),
                                 kGroundHalfWidthInExtents * setup.extent()),
                     kGroundColour});
  if (p.sphere_enabled)
    parts.push_back({sphere_mesh(p.sphere_centre, kSphereDrawnRadius * p.sphere_radius, kSphereRings, kSphereSegments),
                     kSphereColour});
  const std::vector<int> samples = mesh_samples(state.n, std::max(width_, height_));
  const int side = static_cast<int>(samples.size());
  parts.push_back({cloth_mesh(state, samples), kClothSolidColour});

  begin_depth_tested_frame();
  glUseProgram(mesh_program_);
  set_uniforms(mesh_uniforms_, state.n, 16);
  const dvec3 light = normalized(kLightDirection);
  glUniform3f(uniform_location(mesh_program_, "eye"), float(eye_.x), float(eye_.y), float(eye_.z));
  glUniform3f(uniform_location(mesh_program_, "light_direction"), float(light.x), float(light.y), float(light.z));
  const GLint solid_colour = uniform_location(mesh_program_, "solid_colour");
  GLuint vao = 0, buffers[4] = {0, 0, 0, 0};
  glGenVertexArrays(1, &vao);
  glGenBuffers(4, buffers);
  glBindVertexArray(vao);
  for (const Part& part : parts) {
    const MeshGeometry& m = part.mesh;
    glBindBuffer(GL_ARRAY_BUFFER, buffers[0]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.positions.size() * sizeof(float)), m.positions.data(),
                 GL_STREAM_DRAW);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, 0, nullptr);
    glBindBuffer(GL_ARRAY_BUFFER, buffers[1]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.normals.size() * sizeof(float)), m.normals.data(),
                 GL_STREAM_DRAW);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 0, nullptr);
    glBindBuffer(GL_ARRAY_BUFFER, buffers[2]);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.nodes.size() * sizeof(int)), m.nodes.data(),
                 GL_STREAM_DRAW);
    glVertexAttribIPointer(2, 1, GL_INT, 0, nullptr);
    for (GLuint a = 0; a < 3; ++a) glEnableVertexAttribArray(a);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, buffers[3]);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(m.indices.size() * sizeof(std::uint32_t)),
                 m.indices.data(), GL_STREAM_DRAW);
    glUniform3fv(solid_colour, 1, part.colour);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(m.indices.size()), GL_UNSIGNED_INT, nullptr);
  }
  glBindVertexArray(0);
  glBindBuffer(GL_ARRAY_BUFFER, 0);
  glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, 0);
  glDeleteBuffers(4, buffers);
  glDeleteVertexArrays(1, &vao);
  glUseProgram(0);
  check_gl("drawing the mesh snapshot");
  write_png_rgb(path, width_, height_, read_rgb());
  std::string what =
      "a lit triangle mesh of the final state, " + std::to_string(side) + "x" + std::to_string(side) + " vertices";
  if (side < state.n)
    what += " (one node in " + std::to_string(samples[1] - samples[0]) + " each way, and the last row and column)";
  if (p.sphere_enabled) what += ", the sphere";
  if (p.ground_enabled) what += ", the ground";
  return what + "; drawn once after the run, not timed";
}

std::map<std::string, std::string> GlRenderer::run_attributes() const {
  const std::string resolution = std::to_string(width_) + "x" + std::to_string(height_);
  if (cuda_raster_)
    return {{"renderer", "cuda"},
            {"renderer_detail",
             "CUDA rasteriser on the backend's stream, one pixel per point into a " + resolution +
                 " RGBA8 image in memory shared with GL (allocated once, the external path's): a kernel of one 64-bit "
                 "atomicMin of depth and colour per point, then a resolve kernel (the compute renderer's passes, "
                 "core/raster.hpp); GL copies the image into its framebuffer only for a snapshot"}};
  if (!compute_)
    return {{"renderer", "points"},
            {"renderer_detail", "GL_POINTS of size " + std::to_string(static_cast<int>(point_size_)) + " px into a " +
                                    resolution + " framebuffer, depth-tested (GL_LESS, 24-bit depth)"}};
  return {{"renderer", "compute"},
          {"renderer_detail",
           std::string("compute rasteriser, one pixel per point into a ") + resolution + " framebuffer: " +
               (raster_.atomic64
                    ? "one pass of one 64-bit atomicMin of depth and colour per point (GL_ARB_gpu_shader_int64, "
                      "GL_NV_shader_atomic_int64), then a resolve pass"
                    : "a pass of a 32-bit atomicMin of depth, a pass of a 32-bit atomicMin of the index at that depth "
                      "(" +
                          raster_.why_32bit + "), then a resolve pass")}};
}

}  // namespace sb
