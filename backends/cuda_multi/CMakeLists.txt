# cuda_multi: one cloth in row slabs over several GPUs, or several slabs of one GPU (its kernels are
# in cuda/). The halo rows move by copies, or through NCCL where CMake found it (cmake/FindNCCL.cmake).

# The ranks of one process per GPU and the handover of NCCL's id (nccl_id_file.hpp) need neither
# CUDA nor NCCL: built everywhere, so that their tests run without a GPU.
add_library(springbench_nccl_id STATIC nccl_id_file.cpp)
sb_export_headers(springbench_nccl_id backends/cuda_multi/nccl_id_file.hpp)

if(SPRINGBENCH_HAVE_CUDA)
  set(sources cuda_multi.cpp device_slabs.cpp)
  if(SPRINGBENCH_HAVE_NCCL)
    list(APPEND sources nccl_transport.cpp)
  endif()
  sb_add_backend_library(cuda_multi ${sources})
  target_link_libraries(springbench_cuda_multi PRIVATE springbench_cuda_common springbench_nccl_id)
  target_compile_definitions(springbench_cuda_multi PRIVATE SB_HAVE_NCCL=${SPRINGBENCH_HAVE_NCCL})
  if(SPRINGBENCH_HAVE_NCCL)
    target_link_libraries(springbench_cuda_multi PRIVATE NCCL::nccl)
  endif()
endif()
