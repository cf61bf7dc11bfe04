# cuda_march: warps marching down column strips (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_march cuda_march.cpp)
  target_link_libraries(springbench_cuda_march PRIVATE springbench_cuda_common)
endif()
