add_library(springbench_driver STATIC driver/sweep.cpp driver/agree.cpp driver/study.cpp)
target_link_libraries(springbench_driver PUBLIC springbench_backends)

add_executable(springbench driver/main.cpp)
target_link_libraries(springbench PRIVATE springbench_driver)
