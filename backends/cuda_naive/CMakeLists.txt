if(SPRINGBENCH_HAVE_CUDA)
  target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cuda_naive.cpp
                                              ${PROJECT_SOURCE_DIR}/cuda/naive_kernels.cu)
  target_link_libraries(springbench_backends PUBLIC CUDA::cudart)
endif()
