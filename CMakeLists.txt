cmake_minimum_required(VERSION 3.25)
# Hopper (H100/H200) is the card this project is measured on; set CMAKE_CUDA_ARCHITECTURES for others.
if(NOT DEFINED CMAKE_CUDA_ARCHITECTURES)
  set(CMAKE_CUDA_ARCHITECTURES 90)
endif()
project(springbench VERSION 0.1.0 LANGUAGES C CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

option(SPRINGBENCH_GL "Build the GL backends (gl_tf, gl_compute) and the renderer" ON)
option(SPRINGBENCH_CUDA "Build the CUDA backends when a CUDA compiler is found" ON)
option(SPRINGBENCH_NCCL "Build cuda_multi (one cloth over several GPUs) when NCCL's header is found" ON)
option(SPRINGBENCH_TESTS "Build the GoogleTest tests" ON)
option(SPRINGBENCH_MICROBENCH "Build the Google Benchmark microbenchmarks" ON)

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(nlohmann_json 3 REQUIRED)

# The host code is compiled without floating-point contraction so that every CPU build rounds the
# same way (cpu_naive == cpu_omp bit for bit, and the CUDA host emulation == cpu_naive).
add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wall> $<$<COMPILE_LANGUAGE:CXX>:-Wextra>
                    $<$<COMPILE_LANGUAGE:CXX>:-ffp-contract=off>)

# ---- Optional parts: GL (EGL + GLEW) and CUDA.
set(SPRINGBENCH_HAVE_GL 0)
if(SPRINGBENCH_GL)
  find_package(OpenGL COMPONENTS OpenGL EGL)
  find_package(GLEW)
  if(OpenGL_OpenGL_FOUND AND OpenGL_EGL_FOUND AND GLEW_FOUND)
    set(SPRINGBENCH_HAVE_GL 1)
  else()
    message(WARNING "springbench: EGL, OpenGL or GLEW not found: building without the GL backends and renderer")
  endif()
endif()

set(SPRINGBENCH_HAVE_CUDA 0)
if(SPRINGBENCH_CUDA)
  include(CheckLanguage)
  check_language(CUDA)
  if(CMAKE_CUDA_COMPILER)
    enable_language(CUDA)
    find_package(CUDAToolkit REQUIRED)
    set(CMAKE_CUDA_STANDARD 17)
    set(CMAKE_CUDA_STANDARD_REQUIRED ON)
    # One CUDA runtime for the whole program: the shared libcudart that CUDA::cudart names, also for
    # the objects nvcc compiles (CMake's default would add the static runtime beside it).
    set(CMAKE_CUDA_RUNTIME_LIBRARY Shared)
    set(SPRINGBENCH_HAVE_CUDA 1)
    # cuda_multi exchanges its halo rows between GPUs through NCCL: it is built only where NCCL's
    # header is found (cmake/FindNCCL.cmake), and loads libnccl.so.2 at run time.
    if(SPRINGBENCH_NCCL)
      list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
      find_package(NCCL)
    endif()
  else()
    message(STATUS "springbench: no CUDA compiler found: building without the CUDA backends")
  endif()
endif()
set(SPRINGBENCH_HAVE_NCCL 0)
if(SPRINGBENCH_HAVE_CUDA AND NCCL_FOUND)
  set(SPRINGBENCH_HAVE_NCCL 1)
endif()
message(STATUS "springbench: GL backends ${SPRINGBENCH_HAVE_GL}, CUDA backends ${SPRINGBENCH_HAVE_CUDA}, "
               "NCCL ${SPRINGBENCH_HAVE_NCCL}")
# Which optional parts this build has, for the code that uses them where they were built (the
# registry, CUDA's interop with GL) and for the tests that skip what is not.
add_compile_definitions(SPRINGBENCH_HAVE_GL=${SPRINGBENCH_HAVE_GL} SPRINGBENCH_HAVE_CUDA=${SPRINGBENCH_HAVE_CUDA})

# ---- Text files built into the binary (shaders, scenarios): the source that defines func(),
# which `header` declares.
function(sb_embed_files out_var func header)
  set(out "${CMAKE_CURRENT_BINARY_DIR}/${func}.cpp")
  list(JOIN ARGN "|" joined)
  add_custom_command(OUTPUT "${out}"
    COMMAND ${CMAKE_COMMAND} -DOUT=${out} -DFUNC=${func} -DHEADER=${header} "-DFILES=${joined}"
            -P ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
    DEPENDS ${ARGN} ${PROJECT_SOURCE_DIR}/cmake/embed_files.cmake
    COMMENT "Embedding ${func}" VERBATIM)
  set(${out_var} "${out}" PARENT_SCOPE)
endfunction()

# ---- Version and commit, refreshed at every build.
set(SB_CUDA_COMPILER_TEXT "")
if(SPRINGBENCH_HAVE_CUDA)
  set(SB_CUDA_COMPILER_TEXT "nvcc ${CMAKE_CUDA_COMPILER_VERSION}, sm ${CMAKE_CUDA_ARCHITECTURES}")
endif()
add_custom_target(sb_build_info ALL
  COMMAND ${CMAKE_COMMAND} -DOUT=${PROJECT_BINARY_DIR}/generated/build_info.hpp -DSRC=${PROJECT_SOURCE_DIR}
          -DVERSION=${PROJECT_VERSION} "-DCUDA_COMPILER=${SB_CUDA_COMPILER_TEXT}" -P ${PROJECT_SOURCE_DIR}/cmake/build_info.cmake
  BYPRODUCTS ${PROJECT_BINARY_DIR}/generated/build_info.hpp
  COMMENT "Recording the git commit" VERBATIM)

# ---- The layers, each a library that may use only those below it (cmake/layers.cmake): core, then
# the CUDA kernels, then the backends and the registry that lists them, then the programs.
include(cmake/layers.cmake)
add_subdirectory(core)
add_subdirectory(cuda)
add_subdirectory(backends)
add_subdirectory(bench)
if(SPRINGBENCH_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
include(cmake/install.cmake)
