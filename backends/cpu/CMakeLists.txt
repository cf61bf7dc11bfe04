target_sources(springbench_backends PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/cpu_backend.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/simd_simulator.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/thread_pinning.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/host_triad.cpp)
# cpu_omp's vector kernels: each in its own file, built for its instruction set and called only
# where the CPU has it (simd_simulator.cpp asks at run time). Not -mfma for AVX2: nothing may fuse.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64|i[3-6]86)$")
  target_sources(springbench_backends PRIVATE
    ${CMAKE_CURRENT_SOURCE_DIR}/simd_avx2.cpp
    ${CMAKE_CURRENT_SOURCE_DIR}/simd_avx512.cpp)
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/simd_avx2.cpp TARGET_DIRECTORY springbench_backends
                              PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/simd_avx512.cpp TARGET_DIRECTORY springbench_backends
                              PROPERTIES COMPILE_OPTIONS "-mavx512f")
endif()
