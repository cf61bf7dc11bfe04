# cuda_smem: the paper's optimised CUDA version (shared-memory tiles) (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_smem cuda_smem.cpp)
  target_link_libraries(springbench_cuda_smem PRIVATE springbench_cuda_common)
endif()
