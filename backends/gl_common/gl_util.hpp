// What every GL backend needs besides the context: error checks, shader programs built from the
// embedded shaders/ files, and timers.
#pragma once

#include <GL/glew.h>

#include <functional>
#include <string>
#include <vector>

namespace sb {

// "GL_INVALID_OPERATION" for GL_INVALID_OPERATION.
const char* gl_error_name(GLenum error);

// Throws BackendError ("GL error GL_OUT_OF_MEMORY after <where>") if GL has recorded an error.
void check_gl(const std::string& where);
// At a pass boundary: checked in debug builds only (release builds check once per frame instead,
// because glGetError stalls the pipeline).
#ifdef NDEBUG
inline void check_gl_pass(const char*) {}
#else
inline void check_gl_pass(const char* where) { check_gl(where); }
#endif

// Compiles one shader. `name` names the source in errors: a compile failure throws BackendError
// with the name and the driver's log (its lines joined by " | ", so the message stays one line).
GLuint compile_shader(GLenum stage, const std::string& name, const std::string& source);

// A stage assembled from embedded shader files (shaders/*): "#version <version>" ("400 core" for
// the vertex pipeline; compute shaders need "430 core"), the `defines` lines, then each file after
// a #line directive that gives it its own source-string number, so that the driver's log points
// into the right file. The error names every file and its number.
GLuint compile_shader_files(GLenum stage, const std::vector<std::string>& files, const std::string& defines = "",
                            const std::string& version = "400 core");

// Links `shaders` (and deletes them). Transform feedback outputs, if any, are captured into
// separate buffers in the order given. A link failure throws BackendError with `name` and the log.
GLuint link_program(const std::string& name, const std::vector<GLuint>& shaders,
                    const std::vector<const char*>& feedback_varyings = {});

// The location of a uniform, or -1 when the program does not use it (glUniform ignores -1).
GLint uniform_location(GLuint program, const std::string& name);

// How a backend times its GL work: GL_TIME_ELAPSED queries where they measure it; otherwise
// glFinish and the host's steady clock. Mesa's llvmpipe is such a driver: its query reads about 0
// around transform feedback and a few per cent of the wall time around a draw (and the whole
// wall time when the span holds a glFinish), because its vertex stage and rasterisation run
// outside the span the query times.
enum class GlTimerKind { TimeElapsedQuery, FinishAndHostClock };

class GlTimer {
 public:
  explicit GlTimer(GlTimerKind kind);
  ~GlTimer();
  GlTimer(const GlTimer&) = delete;
  GlTimer& operator=(const GlTimer&) = delete;
  GlTimerKind kind() const { return kind_; }
  void begin();
  // Ends the span and returns its time in ms; blocks until the GL work in it has finished.
  double end_ms();

 private:
  GlTimerKind kind_;
  GLuint query_ = 0;
  double host_start_ms_ = 0;
};

// The timer picked for some work, and the calibration it was picked by.
struct TimerChoice {
  GlTimerKind kind = GlTimerKind::FinishAndHostClock;
  double query_ms = 0, host_ms = 0;  // the calibration's query reading and wall time
  std::string describe() const;      // for the run attributes
};

// Counts how many repeats of `work` (idempotent GL commands) take kTimerCalibrationMs, then times
// that many inside one GL_TIME_ELAPSED query, as a frame is timed (no glFinish within), against
// the host clock. The query is chosen if it read between half and all of the wall time: on a GPU
// it reads nearly all of it (idle gaps count on the GPU's clock too); llvmpipe's reads a small part.
constexpr double kTimerCalibrationMs = 20;
TimerChoice pick_timer(const std::function<void()>& work);

double host_now_ms();  // steady clock

}  // namespace sb
