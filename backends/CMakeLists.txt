# Every backend folder adds its sources to springbench_backends; registry.cpp lists them by name.
add_library(springbench_backends STATIC registry.cpp)
target_link_libraries(springbench_backends PUBLIC springbench_core)
target_compile_definitions(springbench_backends PUBLIC
  SPRINGBENCH_HAVE_GL=${SPRINGBENCH_HAVE_GL} SPRINGBENCH_HAVE_CUDA=${SPRINGBENCH_HAVE_CUDA})

file(GLOB backend_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS backend_dirs)
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
