# cuda_lanes: sixteen lanes per node, for small grids (its kernels are in cuda/).
if(SPRINGBENCH_HAVE_CUDA)
  sb_add_backend_library(cuda_lanes cuda_lanes.cpp)
  target_link_libraries(springbench_cuda_lanes PRIVATE springbench_cuda_common)
endif()
