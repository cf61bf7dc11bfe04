find_package(GTest REQUIRED)
add_executable(springbench_tests test_physics.cpp)
target_link_libraries(springbench_tests PRIVATE springbench_driver GTest::gtest GTest::gtest_main)
target_compile_definitions(springbench_tests PRIVATE SPRINGBENCH_BINARY="$<TARGET_FILE:springbench>"
                                                   SPRINGBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(springbench_tests springbench)
include(GoogleTest)
gtest_discover_tests(springbench_tests DISCOVERY_TIMEOUT 60)
