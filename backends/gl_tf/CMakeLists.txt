# gl_tf: the paper's vertex shader + transform feedback pipeline (needs backends/gl_common).
if(NOT SPRINGBENCH_HAVE_GL)
  return()
endif()
target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/gl_tf_backend.cpp)
