# cuda_multi: one cloth in row slabs over several GPUs, or several slabs of one GPU (its kernels are
# in cuda/). The halo rows move through NCCL or by copies; the backend is built only where CMake
# found CUDA and NCCL (cmake/FindNCCL.cmake).

# The ranks of one process per GPU and the handover of NCCL's id (nccl_id_file.hpp) need neither
# CUDA nor NCCL: built everywhere, so that their tests run without a GPU.
add_library(springbench_nccl_id STATIC nccl_id_file.cpp)
sb_export_headers(springbench_nccl_id backends/cuda_multi/nccl_id_file.hpp)

if(SPRINGBENCH_HAVE_NCCL)
  sb_add_backend_library(cuda_multi cuda_multi.cpp device_slabs.cpp nccl_transport.cpp)
  target_link_libraries(springbench_cuda_multi PRIVATE springbench_cuda_common springbench_nccl_id NCCL::nccl)
endif()
