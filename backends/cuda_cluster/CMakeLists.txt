# cuda_cluster: a small grid in one thread-block cluster (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_cluster cuda_cluster.cpp)
  target_link_libraries(springbench_cuda_cluster PRIVATE springbench_cuda_common)
endif()
