if(SPRINGBENCH_HAVE_CUDA)
  target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cuda_march.cpp)
  sb_add_cuda_kernels(${PROJECT_SOURCE_DIR}/cuda/march_kernels.cu)
  target_link_libraries(springbench_backends PUBLIC CUDA::cudart)
  # A tuning study's build (issue 12): definitions for the march kernels only, e.g.
  # -DSPRINGBENCH_MARCH_TUNING="SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4" (cuda/march.hpp and
  # cuda/march_kernels.cu say what each does); each run records them in its cuda_variant.
  set(SPRINGBENCH_MARCH_TUNING "" CACHE STRING "cuda_march's tuning definitions (a study build)")
  if(SPRINGBENCH_MARCH_TUNING)
    set_source_files_properties(${PROJECT_SOURCE_DIR}/cuda/march_kernels.cu ${PROJECT_SOURCE_DIR}/cuda/march_kernels_fast.cu
      TARGET_DIRECTORY springbench_backends PROPERTIES COMPILE_DEFINITIONS "${SPRINGBENCH_MARCH_TUNING}")
  endif()
endif()
