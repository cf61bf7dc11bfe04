# What every CUDA backend shares: the Backend implementation (cuda_backend.cpp), which each runs
# with its own kernel set from cuda/; RAII for device memory, the device probe and environment,
# the copy-bandwidth measurement, and CUDA-GL interop.
if(NOT SPRINGBENCH_HAVE_CUDA)
  return()
endif()
sb_add_backend_library(cuda_common cuda_backend.cpp cuda_device.cpp gl_interop.cpp external_interop.cpp)
target_link_libraries(springbench_cuda_common PUBLIC springbench_cuda)
# --render-path external and --renderer cuda import memory into the GL renderer's context.
if(SPRINGBENCH_HAVE_GL)
  target_link_libraries(springbench_cuda_common PRIVATE springbench_gl_common)
endif()

# cuda_gl_interop.h includes GL/gl.h; without it the interop path reports that it was not built.
find_path(SB_GL_GL_H_DIR GL/gl.h)
if(SB_GL_GL_H_DIR)
  set(sb_interop 1)
  target_include_directories(springbench_cuda_common SYSTEM PRIVATE ${SB_GL_GL_H_DIR})
else()
  set(sb_interop 0)
  message(WARNING "springbench: GL/gl.h not found: the CUDA backends are built without CUDA-GL interop")
endif()
target_compile_definitions(springbench_cuda_common
  PRIVATE SB_CUDA_GL_INTEROP=${sb_interop} "SB_CUDA_ARCHITECTURES=\"${CMAKE_CUDA_ARCHITECTURES}\"")
