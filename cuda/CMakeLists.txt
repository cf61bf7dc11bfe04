# cuda: the CUDA kernels of every CUDA backend. Includes only cuda/ and core/.
#   springbench_cuda_headers  the headers, in every build: g++ compiles their __host__ __device__
#                             functions for the host emulation (tests/test_cuda_emulation.cpp)
#   springbench_cuda          (with CUDA) the kernels in both arithmetics, the error check and
#                             --renderer cuda's rasteriser
add_library(springbench_cuda_headers INTERFACE)
sb_export_headers(springbench_cuda_headers cuda)
target_link_libraries(springbench_cuda_headers INTERFACE springbench_core)

if(NOT SPRINGBENCH_HAVE_CUDA)
  return()
endif()

# Each kernel source is compiled twice (kernel_math.hpp): exact (-fmad=false; IEEE division and
# square root are nvcc's defaults), bit-identical to cpu_naive, and fast (--use_fast_math).
set(kernel_sources naive_kernels.cu smem_kernels.cu fused_kernels.cu march_kernels.cu lanes_kernels.cu
                   cluster_kernels.cu multi_kernels.cu)
add_library(springbench_cuda_kernels_exact OBJECT ${kernel_sources})
target_compile_definitions(springbench_cuda_kernels_exact PRIVATE SB_FAST_MATH=0)
target_compile_options(springbench_cuda_kernels_exact PRIVATE -fmad=false)
add_library(springbench_cuda_kernels_fast OBJECT ${kernel_sources})
target_compile_definitions(springbench_cuda_kernels_fast PRIVATE SB_FAST_MATH=1)
target_compile_options(springbench_cuda_kernels_fast PRIVATE --use_fast_math)
foreach(kernels IN ITEMS springbench_cuda_kernels_exact springbench_cuda_kernels_fast)
  target_link_libraries(${kernels} PRIVATE springbench_cuda_headers CUDA::cudart)
  target_compile_options(${kernels} PRIVATE -Xcompiler=-Wall)
endforeach()

# A tuning study's build: definitions for the march kernels only, e.g.
# -DSPRINGBENCH_MARCH_TUNING="SB_MARCH_PREFETCH=1;SB_MARCH_MIN_BLOCKS=4" (march.hpp and
# march_kernels.cu say what each does); each run records them in its cuda_variant.
set(SPRINGBENCH_MARCH_TUNING "" CACHE STRING "cuda_march's tuning definitions (a study build)")
if(SPRINGBENCH_MARCH_TUNING)
  set_source_files_properties(march_kernels.cu PROPERTIES COMPILE_DEFINITIONS "${SPRINGBENCH_MARCH_TUNING}")
endif()

add_library(springbench_cuda STATIC cuda_check.cpp raster_kernels.cu diagnostics_kernels.cu frame_gate_kernels.cu)
target_link_libraries(springbench_cuda PUBLIC springbench_cuda_headers CUDA::cudart
                                       PRIVATE springbench_cuda_kernels_exact springbench_cuda_kernels_fast)
# --renderer cuda projects as core/raster.hpp's host emulation does, and the diagnostics round each
# node's terms as the host does: no contraction.
target_compile_options(springbench_cuda PRIVATE $<$<COMPILE_LANGUAGE:CUDA>:-fmad=false> $<$<COMPILE_LANGUAGE:CUDA>:-Xcompiler=-Wall>)
# Error messages name files relative to the source tree (cuda_check.cpp).
target_compile_definitions(springbench_cuda PRIVATE "SB_CUDA_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}/\"")
