# gl_tf and gl_tf_passthrough: the paper's vertex shader + transform feedback pipeline.
if(SPRINGBENCH_HAVE_GL)
  sb_add_backend_library(gl_tf gl_tf_backend.cpp)
  target_link_libraries(springbench_gl_tf PRIVATE springbench_gl_common)
endif()
