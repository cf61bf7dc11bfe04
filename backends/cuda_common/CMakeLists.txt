# The code cuda_naive and cuda_smem share: error checks, RAII, device probe and environment, the
# copy-bandwidth measurement, CUDA-GL interop and the Backend implementation. The kernels are
# added by backends/cuda_naive and backends/cuda_smem.
if(SPRINGBENCH_HAVE_CUDA)
  target_sources(springbench_backends PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/cuda_backend.cpp
    ${PROJECT_SOURCE_DIR}/cuda/cuda_check.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/cuda_device.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/gl_interop.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/external_interop.cpp
    ${PROJECT_SOURCE_DIR}/cuda/raster_kernels.cu)
  # --renderer cuda projects as core/raster.hpp's host emulation does: no contraction.
  set_source_files_properties(${PROJECT_SOURCE_DIR}/cuda/raster_kernels.cu TARGET_DIRECTORY springbench_backends
                              PROPERTIES COMPILE_OPTIONS "-fmad=false")
  target_link_libraries(springbench_backends PUBLIC CUDA::cudart)

  # cuda_gl_interop.h includes GL/gl.h; without it the interop path reports that it was not built.
  find_path(SB_GL_GL_H_DIR GL/gl.h)
  if(SB_GL_GL_H_DIR)
    set(sb_interop 1)
    target_include_directories(springbench_backends SYSTEM PRIVATE ${SB_GL_GL_H_DIR})
  else()
    set(sb_interop 0)
    message(WARNING "springbench: GL/gl.h not found: the CUDA backends are built without CUDA-GL interop")
  endif()

  target_compile_options(springbench_backends PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall>)
  target_compile_definitions(springbench_backends
    PRIVATE SB_CUDA_GL_INTEROP=${sb_interop} "SB_CUDA_ARCHITECTURES=\"${CMAKE_CUDA_ARCHITECTURES}\""
            "SB_CUDA_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}/\"")
endif()

# One CUDA runtime for the whole program: the shared libcudart that CUDA::cudart names, also for
# the objects nvcc compiles (CMake's default would add the static runtime beside it).
if(SPRINGBENCH_HAVE_CUDA)
  set_target_properties(springbench_backends PROPERTIES CUDA_RUNTIME_LIBRARY Shared)
endif()
