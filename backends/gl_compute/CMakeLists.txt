# gl_compute: the GLSL compute-shader backend over shader storage buffers.
if(SPRINGBENCH_HAVE_GL)
  sb_add_backend_library(gl_compute gl_compute_backend.cpp)
  # gl_compute.hpp's checks take gl_common's ComputeLimits.
  target_link_libraries(springbench_gl_compute PUBLIC springbench_gl_common)
endif()
