# Every backend folder adds its sources to springbench_backends; registry.cpp lists them by name.
add_library(springbench_backends STATIC registry.cpp)
target_link_libraries(springbench_backends PUBLIC springbench_core)
target_compile_definitions(springbench_backends PUBLIC
  SPRINGBENCH_HAVE_GL=${SPRINGBENCH_HAVE_GL} SPRINGBENCH_HAVE_CUDA=${SPRINGBENCH_HAVE_CUDA})

# A CUDA backend's kernel sources: each compiled exact (-fmad=false; IEEE division and square root are
# nvcc's defaults) and, through its *_fast.cu twin, with --use_fast_math (cuda/kernel_math.hpp).
function(sb_add_cuda_kernels)
  foreach(exact IN LISTS ARGN)
    string(REPLACE ".cu" "_fast.cu" fast "${exact}")
    target_sources(springbench_backends PRIVATE ${exact} ${fast})
    set_source_files_properties(${exact} TARGET_DIRECTORY springbench_backends PROPERTIES COMPILE_OPTIONS "-fmad=false")
    set_source_files_properties(${fast} TARGET_DIRECTORY springbench_backends PROPERTIES COMPILE_OPTIONS "--use_fast_math")
  endforeach()
endfunction()

file(GLOB backend_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS backend_dirs)
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
