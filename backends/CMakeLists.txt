# One library per backend folder, each linking only what it uses, and the registry, which links
# every backend that was built and lists them by name (registry.cpp). Nothing links the registry
# but the programs (bench/) and the tests, so no backend can reach another through it.

# sb_add_backend_library(<folder> <source>...): springbench_<folder>, the library of backends/<folder>,
# exporting that folder's headers (cmake/layers.cmake) and linking core. What else it uses, its
# CMakeLists.txt links.
function(sb_add_backend_library folder)
  add_library(springbench_${folder} STATIC ${ARGN})
  sb_export_headers(springbench_${folder} backends/${folder})
  target_link_libraries(springbench_${folder} PUBLIC springbench_core)
endfunction()

# The shared layers first: gl_common (the GL context, the renderer and what the GL backends share)
# and cuda_common (the Backend implementation of every CUDA backend), then the backends.
add_subdirectory(cpu)
add_subdirectory(gl_common)
add_subdirectory(gl_tf)
add_subdirectory(gl_compute)
add_subdirectory(cuda_common)
add_subdirectory(cuda_naive)
add_subdirectory(cuda_smem)
add_subdirectory(cuda_fused)
add_subdirectory(cuda_march)
add_subdirectory(cuda_lanes)
add_subdirectory(cuda_cluster)
add_subdirectory(cuda_multi)

add_library(springbench_registry STATIC registry.cpp)
sb_export_headers(springbench_registry backends/registry.hpp)
target_link_libraries(springbench_registry PUBLIC springbench_core PRIVATE springbench_cpu)
if(SPRINGBENCH_HAVE_GL)
  target_link_libraries(springbench_registry PRIVATE springbench_gl_common springbench_gl_tf springbench_gl_compute)
endif()
if(SPRINGBENCH_HAVE_CUDA)
  target_link_libraries(springbench_registry PRIVATE springbench_cuda_common springbench_cuda_naive springbench_cuda_smem
                                                     springbench_cuda_fused springbench_cuda_march springbench_cuda_lanes
                                                     springbench_cuda_cluster)
endif()
# cuda_multi where CMake found NCCL (the registry names the reason where not).
target_compile_definitions(springbench_registry PRIVATE SPRINGBENCH_HAVE_NCCL=${SPRINGBENCH_HAVE_NCCL})
if(SPRINGBENCH_HAVE_NCCL)
  target_link_libraries(springbench_registry PRIVATE springbench_cuda_multi)
endif()
