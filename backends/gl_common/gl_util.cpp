#include "gl_util.hpp"

#include <chrono>
#include <cstdio>
#include <sstream>

#include "core/backend.hpp"
#include "embedded_shaders.hpp"

namespace sb {

const char* gl_error_name(GLenum error) {
  switch (error) {
    case GL_NO_ERROR: return "GL_NO_ERROR";
    case GL_INVALID_ENUM: return "GL_INVALID_ENUM";
    case GL_INVALID_VALUE: return "GL_INVALID_VALUE";
    case GL_INVALID_OPERATION: return "GL_INVALID_OPERATION";
    case GL_INVALID_FRAMEBUFFER_OPERATION: return "GL_INVALID_FRAMEBUFFER_OPERATION";
    case GL_OUT_OF_MEMORY: return "GL_OUT_OF_MEMORY";
    case GL_STACK_UNDERFLOW: return "GL_STACK_UNDERFLOW";
    case GL_STACK_OVERFLOW: return "GL_STACK_OVERFLOW";
    default: return "an unknown GL error";
  }
}

void check_gl(const std::string& where) {
  GLenum first = glGetError();
  if (first == GL_NO_ERROR) return;
  int more = 0;
  while (glGetError() != GL_NO_ERROR && more < 100) ++more;  // drain, so that the next check starts clean
  std::string message = std::string("GL error ") + gl_error_name(first) + " after " + where;
  if (more) message += " (and " + std::to_string(more) + " more)";
  throw BackendError(message);
}

namespace {

std::string one_line(const std::string& log) {
  std::istringstream in(log);
  std::string line, out;
  while (std::getline(in, line)) {
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) out += (out.empty() ? "" : " | ") + line;
  }
  return out.empty() ? "(the driver gave no log)" : out;
}

// A shader's or a program's info log: the two differ only in the GL functions that read it.
template <typename GetParameter, typename GetLog>
std::string info_log(GLuint object, GetParameter get_parameter, GetLog get_log) {
  GLint length = 0;
  get_parameter(object, GL_INFO_LOG_LENGTH, &length);
  std::string log(length > 0 ? length : 0, '\0');
  if (length > 0) get_log(object, length, nullptr, &log[0]);
  return log.c_str();
}

std::string shader_log(GLuint shader) { return info_log(shader, glGetShaderiv, glGetShaderInfoLog); }
std::string program_log(GLuint program) { return info_log(program, glGetProgramiv, glGetProgramInfoLog); }

const char* stage_name(GLenum stage) {
  switch (stage) {
    case GL_VERTEX_SHADER: return "vertex";
    case GL_FRAGMENT_SHADER: return "fragment";
    case GL_COMPUTE_SHADER: return "compute";
    default: return "other";
  }
}

}  // namespace

GLuint compile_shader(GLenum stage, const std::string& name, const std::string& source) {
  GLuint shader = glCreateShader(stage);
  if (!shader) throw BackendError("glCreateShader failed for " + name + " (" + gl_error_name(glGetError()) + ")");
  const char* text = source.c_str();
  glShaderSource(shader, 1, &text, nullptr);
  glCompileShader(shader);
  GLint ok = GL_FALSE;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    std::string log = shader_log(shader);
    glDeleteShader(shader);
    throw BackendError(std::string(stage_name(stage)) + " shader " + name + " failed to compile: " + one_line(log));
  }
  return shader;
}

GLuint compile_shader_files(GLenum stage, const std::vector<std::string>& files, const std::string& defines,
                            const std::string& version) {
  std::string source = "#version " + version + "\n" + defines;
  if (!source.empty() && source.back() != '\n') source += '\n';
  std::string name, legend;
  for (size_t i = 0; i < files.size(); ++i) {
    const EmbeddedFile* f = find_embedded(embedded_shaders(), files[i]);
    if (!f) throw BackendError("shader file " + files[i] + " is not built into this binary");
    source += "#line 1 " + std::to_string(i + 1) + "\n" + f->text + "\n";
    name += (name.empty() ? "" : " + ") + files[i];
    legend += (legend.empty() ? "" : ", ") + std::to_string(i + 1) + " = " + files[i];
  }
  std::string variant = defines.empty() ? "" : " [" + one_line(defines) + "]";
  return compile_shader(
      stage,
      name + variant + " (log positions are source:line in each file, " + legend + "; Mesa's compiler gives source 0)",
      source);
}

GLuint link_program(const std::string& name, const std::vector<GLuint>& shaders,
                    const std::vector<const char*>& feedback_varyings) {
  GLuint program = glCreateProgram();
  for (GLuint s : shaders) glAttachShader(program, s);
  if (!feedback_varyings.empty())
    glTransformFeedbackVaryings(program, static_cast<GLsizei>(feedback_varyings.size()), feedback_varyings.data(),
                                GL_SEPARATE_ATTRIBS);
  glLinkProgram(program);
  for (GLuint s : shaders) {
    glDetachShader(program, s);
    glDeleteShader(s);
  }
  GLint ok = GL_FALSE;
  glGetProgramiv(program, GL_LINK_STATUS, &ok);
  if (!ok) {
    std::string log = program_log(program);
    glDeleteProgram(program);
    throw BackendError("shader program " + name + " failed to link: " + one_line(log));
  }
  check_gl("linking " + name);
  return program;
}

GLint uniform_location(GLuint program, const std::string& name) { return glGetUniformLocation(program, name.c_str()); }

double host_now_ms() {
  using namespace std::chrono;
  return duration<double, std::milli>(steady_clock::now().time_since_epoch()).count();
}

GlTimer::GlTimer(GlTimerKind kind) : kind_(kind) {
  if (kind_ == GlTimerKind::TimeElapsedQuery) glGenQueries(1, &query_);
}

GlTimer::~GlTimer() {
  if (query_) glDeleteQueries(1, &query_);
}

void GlTimer::begin() {
  if (kind_ == GlTimerKind::TimeElapsedQuery) {
    glBeginQuery(GL_TIME_ELAPSED, query_);
  } else {
    glFinish();  // earlier work must not count
    host_start_ms_ = host_now_ms();
  }
}

double GlTimer::end_ms() {
  if (kind_ == GlTimerKind::TimeElapsedQuery) {
    glEndQuery(GL_TIME_ELAPSED);
    GLuint64 ns = 0;
    glGetQueryObjectui64v(query_, GL_QUERY_RESULT, &ns);  // waits for the result
    return double(ns) * 1e-6;
  }
  glFinish();
  return host_now_ms() - host_start_ms_;
}

TimerChoice pick_timer(const std::function<void()>& work) {
  TimerChoice c;
  GLint bits = 0;
  glGetQueryiv(GL_TIME_ELAPSED, GL_QUERY_COUNTER_BITS, &bits);
  // Repeats of the work until they take kTimerCalibrationMs, counted on the host clock.
  int repeats = 0;
  glFinish();
  double start = host_now_ms();
  do {
    work();
    glFinish();
    ++repeats;
  } while (host_now_ms() - start < kTimerCalibrationMs);
  // The same repeats inside one query, as a backend's frame is timed: no glFinish within.
  GLuint query = 0;
  glGenQueries(1, &query);
  glFinish();
  start = host_now_ms();
  if (bits > 0) glBeginQuery(GL_TIME_ELAPSED, query);
  for (int i = 0; i < repeats; ++i) work();
  if (bits > 0) {
    glEndQuery(GL_TIME_ELAPSED);
    GLuint64 ns = 0;
    glGetQueryObjectui64v(query, GL_QUERY_RESULT, &ns);
    c.query_ms = double(ns) * 1e-6;
  }
  glFinish();
  c.host_ms = host_now_ms() - start;
  glDeleteQueries(1, &query);
  check_gl("the timer calibration");
  // The GPU's span lies inside the host's, so a reading above the wall time is as wrong as one
  // near 0; 5% above allows for the two clocks' differences.
  const bool plausible = c.query_ms >= 0.5 * c.host_ms && c.query_ms <= 1.05 * c.host_ms;
  c.kind = plausible ? GlTimerKind::TimeElapsedQuery : GlTimerKind::FinishAndHostClock;
  return c;
}

std::string TimerChoice::describe() const {
  char ratio[160];
  std::snprintf(ratio, sizeof ratio, "%.4g ms over a calibration of %.1f ms wall time", query_ms, host_ms);
  return kind == GlTimerKind::TimeElapsedQuery
             ? std::string("GL_TIME_ELAPSED query (it read ") + ratio + ")"
             : std::string("glFinish + host steady clock (GL_TIME_ELAPSED read ") + ratio + " on this driver)";
}

}  // namespace sb
