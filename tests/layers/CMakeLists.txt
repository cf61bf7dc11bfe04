# The layers the build enforces (cmake/layers.cmake), tested: for each layer, the headers its
# target's include directories reach and those they must not, so that a source of that layer
# including one of them fails to build; and no include that climbs out of its folder.

# sb_layer_test(<layer> <target> FOUND <header>... MISSING <header>...): the test layers_<layer>,
# preprocessing with <target>'s include directories (what the layer's own sources compile with).
function(sb_layer_test layer target)
  cmake_parse_arguments(arg "" "" "FOUND;MISSING" ${ARGN})
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    set(property INTERFACE_INCLUDE_DIRECTORIES)
  else()
    set(property INCLUDE_DIRECTORIES)
  endif()
  list(JOIN arg_FOUND "|" found)
  list(JOIN arg_MISSING "|" missing)
  add_test(NAME layers_${layer}
    COMMAND ${CMAKE_COMMAND} -DCOMPILER=${CMAKE_CXX_COMPILER} -DLAYER=${layer}
            "-DINCLUDES=$<JOIN:$<TARGET_PROPERTY:${target},${property}>,|>" "-DFOUND=${found}" "-DMISSING=${missing}"
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/probes -P ${CMAKE_CURRENT_SOURCE_DIR}/check_includes.cmake)
endfunction()

# core includes only core.
sb_layer_test(core springbench_core
  FOUND core/backend.hpp core/cpu_simulator.hpp
  MISSING cuda/kernels.hpp backends/registry.hpp backends/cpu/cpu_backend.hpp bench/driver/sweep.hpp)
# cuda includes only cuda and core: never the backends that run its kernels.
sb_layer_test(cuda springbench_cuda_headers
  FOUND cuda/host_emulation.hpp core/model.hpp
  MISSING backends/cuda_common/cuda_backend.hpp backends/registry.hpp)
# A backend reaches core and the shared layers it links, never another backend or the registry.
sb_layer_test(cpu springbench_cpu
  FOUND backends/cpu/simd_simulator.hpp
  MISSING backends/gl_common/gl_context.hpp cuda/kernels.hpp backends/registry.hpp)
# The programs reach backends through the registry only.
sb_layer_test(driver springbench_driver
  FOUND backends/registry.hpp bench/driver/cli_parse.hpp core/cpu_simulator.hpp
  MISSING backends/cpu/simd_simulator.hpp backends/gl_common/gl_renderer.hpp cuda/kernels.hpp)
# cuda_multi's ranks and id file, built without CUDA, reach nothing but themselves.
sb_layer_test(nccl_id springbench_nccl_id
  FOUND backends/cuda_multi/nccl_id_file.hpp
  MISSING backends/cuda_multi/cuda_multi.hpp core/backend.hpp cuda/slabs.hpp)
if(SPRINGBENCH_HAVE_GL)
  # gl_common (the renderer) does not include the GL backends that use it.
  sb_layer_test(gl_common springbench_gl_common
    FOUND backends/gl_common/gl_renderer.hpp
    MISSING backends/gl_compute/gl_compute.hpp backends/gl_tf/gl_tf_backend.hpp backends/registry.hpp)
  sb_layer_test(gl_compute springbench_gl_compute
    FOUND backends/gl_compute/gl_compute.hpp backends/gl_common/gl_renderer.hpp
    MISSING backends/gl_tf/gl_tf_backend.hpp backends/registry.hpp)
endif()
if(SPRINGBENCH_HAVE_CUDA)
  sb_layer_test(cuda_kernels springbench_cuda_kernels_exact
    FOUND cuda/kernels.hpp cuda/kernel_launch.hpp
    MISSING backends/cuda_common/cuda_backend.hpp backends/cuda_naive/cuda_naive.hpp)
  sb_layer_test(cuda_common springbench_cuda_common
    FOUND backends/cuda_common/cuda_backend.hpp cuda/kernels.hpp
    MISSING backends/cuda_naive/cuda_naive.hpp backends/registry.hpp)
  sb_layer_test(cuda_naive springbench_cuda_naive
    FOUND backends/cuda_naive/cuda_naive.hpp backends/cuda_common/cuda_backend.hpp
    MISSING backends/cuda_smem/cuda_smem.hpp backends/registry.hpp)
endif()
if(SPRINGBENCH_HAVE_NCCL)
  # cuda_multi's NCCL loader reaches NCCL's header only.
  sb_layer_test(nccl_library springbench_nccl_library
    FOUND backends/cuda_multi/nccl_library.hpp nccl.h
    MISSING backends/cuda_multi/cuda_multi.hpp core/backend.hpp cuda/slabs.hpp)
  sb_layer_test(cuda_multi springbench_cuda_multi
    FOUND backends/cuda_multi/cuda_multi.hpp backends/cuda_common/device_memory.hpp cuda/slabs.hpp
    MISSING backends/cuda_naive/cuda_naive.hpp backends/registry.hpp)
endif()

add_test(NAME layers_include_paths
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/scan_includes.cmake)
