target_sources(springbench_backends PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cpu_backend.cpp)
