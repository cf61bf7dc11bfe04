# cuda_naive: the paper's unoptimised CUDA version (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_naive cuda_naive.cpp)
  target_link_libraries(springbench_cuda_naive PRIVATE springbench_cuda_common)
endif()
