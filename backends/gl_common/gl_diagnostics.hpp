// The GL backends' device diagnostics: shaders/diagnostics.comp's reduction over a grid's state in
// its GL buffers, so that a frame with diagnostics never reads the whole state back (32 bytes come
// back). Needs compute shaders and double precision in shaders (OpenGL 4.3).
#pragma once

#include <GL/glew.h>

#include <memory>
#include <string>

#include "core/diagnostics.hpp"
#include "core/model.hpp"
#include "gl_state.hpp"

namespace sb {

class GlContext;

class GlDiagnostics {
 public:
  // Why `context` cannot run them ("" when it can).
  static std::string support_problem(const GlContext& context);
  // Builds the programs and the buffers (in the current context); the displacement is first
  // measured from the positions in `initial_positions`. Throws BackendError with the reason.
  GlDiagnostics(const RunSetup& setup, GLuint initial_positions);
  ~GlDiagnostics();
  GlDiagnostics(const GlDiagnostics&) = delete;
  GlDiagnostics& operator=(const GlDiagnostics&) = delete;

  // The diagnostics of the state in `state`, the displacement from the previous call's positions.
  StateDiagnostics run(StateBuffers state);
  // A GL backend's Backend::device_diagnostics: false where it has none (`d` null).
  static bool run(const std::unique_ptr<GlDiagnostics>& d, StateBuffers state, StateDiagnostics& out);
  static std::string description();

 private:
  GLuint blocks_program_ = 0, final_program_ = 0;
  GlBufferPool pool_;
  GLuint params_ = 0, partials_ = 0, before_ = 0;
  int groups_ = 0;
  long long nodes_ = 0;
};

}  // namespace sb
