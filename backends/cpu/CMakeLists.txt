# cpu_naive, cpu_omp and cpu_f64 (cpu_backend.cpp), and the host's memory bandwidth (host_triad.cpp).
sb_add_backend_library(cpu cpu_backend.cpp simd_simulator.cpp thread_pinning.cpp host_triad.cpp)
# cpu_omp's vector kernels: each in its own file, built for its instruction set and called only
# where the CPU has it (simd_simulator.cpp asks at run time). Not -mfma for AVX2: nothing may fuse.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64|i[3-6]86)$")
  target_sources(springbench_cpu PRIVATE simd_avx2.cpp simd_avx512.cpp)
  set_source_files_properties(simd_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties(simd_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f")
endif()
