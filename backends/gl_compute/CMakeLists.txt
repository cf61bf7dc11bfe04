# gl_compute: the GLSL compute-shader backend over shader storage buffers (needs backends/gl_common).
if(NOT SPRINGBENCH_HAVE_GL)
  return()
endif()
target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/gl_compute_backend.cpp)
