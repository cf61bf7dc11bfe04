# cuda_fused: temporal blocking, K substeps per launch (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_fused cuda_fused.cpp)
  target_link_libraries(springbench_cuda_fused PRIVATE springbench_cuda_common)
endif()
