# cuda_multi: one cloth in row slabs over several GPUs, or several slabs of one GPU (its kernels are
# in cuda/). The halo rows move through NCCL or by copies; the backend is built only where CMake
# found CUDA and NCCL's header (cmake/FindNCCL.cmake).

# The ranks of one process per GPU and the handover of NCCL's id (nccl_id_file.hpp) need neither
# CUDA nor NCCL: built everywhere, so that their tests run without a GPU.
add_library(springbench_nccl_id STATIC nccl_id_file.cpp)
sb_export_headers(springbench_nccl_id backends/cuda_multi/nccl_id_file.hpp)

if(SPRINGBENCH_HAVE_NCCL)
  # NCCL loaded at run time (nccl_library.hpp): nothing links libnccl, so no program needs it to
  # start and the package does not bundle it. Its own library, so that the tests reach the loader.
  add_library(springbench_nccl_library STATIC nccl_library.cpp)
  sb_export_headers(springbench_nccl_library backends/cuda_multi/nccl_library.hpp)
  target_link_libraries(springbench_nccl_library PUBLIC NCCL::headers PRIVATE ${CMAKE_DL_LIBS})
  if(NCCL_LIBRARY)
    # Tried after the soname: an NCCL outside the loader's search, where this build found it.
    get_filename_component(nccl_dir "${NCCL_LIBRARY}" DIRECTORY)
    target_compile_definitions(springbench_nccl_library PRIVATE SPRINGBENCH_NCCL_BUILD_DIR="${nccl_dir}")
  endif()

  sb_add_backend_library(cuda_multi cuda_multi.cpp device_slabs.cpp nccl_transport.cpp)
  target_link_libraries(springbench_cuda_multi PRIVATE springbench_cuda_common springbench_nccl_id
                                                       springbench_nccl_library)
endif()
