# The programs: springbench (driver/) and springbench_microbench. They reach the backends only
# through the registry (backends/registry.hpp) and the Backend interface (core/backend.hpp).
add_library(springbench_driver STATIC driver/sweep.cpp driver/agree.cpp driver/study.cpp driver/merge.cpp
                                      driver/gpus.cpp)
# bench/: the driver's headers (the command-line parsing both programs share) and
# scalar_reference.hpp (the microbenchmark's and its test's).
sb_export_headers(springbench_driver bench)
target_link_libraries(springbench_driver PUBLIC springbench_registry)

add_executable(springbench driver/main.cpp)
target_link_libraries(springbench PRIVATE springbench_driver)

# ---- Google Benchmark microbenchmarks: springbench_microbench, gated by scripts/perf_gate.py.
if(SPRINGBENCH_MICROBENCH)
  find_package(benchmark REQUIRED)
  add_executable(springbench_microbench microbench.cpp)
  target_link_libraries(springbench_microbench PRIVATE springbench_driver benchmark::benchmark)
  if(SPRINGBENCH_TESTS)
    # The CI self-gate: a short real run of the CPU benchmarks, a second run gated against it
    # (tests/python/test_perf_gate.py SelfGate). Alone (RUN_SERIAL): its timings share no core with
    # another test.
    enable_testing()
    add_test(NAME perf_self_gate COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/python/test_perf_gate.py SelfGate)
    set_tests_properties(perf_self_gate PROPERTIES RUN_SERIAL TRUE TIMEOUT 600
      ENVIRONMENT "SPRINGBENCH_MICROBENCH=$<TARGET_FILE:springbench_microbench>")
  endif()
endif()
