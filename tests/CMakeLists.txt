# Every tests/test_*.cpp is part of one GoogleTest binary; tests/*.cu would need CUDA and are
# not used: GPU tests call the backends through the Backend interface and skip without a GPU.
find_package(GTest REQUIRED)
file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
add_executable(springbench_tests ${test_sources})
# Beside the programs' libraries, the layers whose headers tests include: cuda/'s host emulation,
# cpu_omp's simulator, the GL renderer and gl_compute's checks, the CUDA error check and interop,
# cuda_multi's NCCL id file.
target_link_libraries(springbench_tests PRIVATE springbench_driver springbench_cpu springbench_cuda_headers
                                                springbench_nccl_id GTest::gtest GTest::gtest_main)
if(SPRINGBENCH_HAVE_GL)
  target_link_libraries(springbench_tests PRIVATE springbench_gl_common springbench_gl_compute)
endif()
if(SPRINGBENCH_HAVE_CUDA)
  target_link_libraries(springbench_tests PRIVATE springbench_cuda springbench_cuda_common)
endif()
if(SPRINGBENCH_HAVE_NCCL)
  target_link_libraries(springbench_tests PRIVATE springbench_nccl_library)  # cuda_multi's NCCL loader
endif()
target_compile_definitions(springbench_tests PRIVATE SPRINGBENCH_HAVE_NCCL=${SPRINGBENCH_HAVE_NCCL}
                                                   SPRINGBENCH_BINARY="$<TARGET_FILE:springbench>"
                                                   SPRINGBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(springbench_tests springbench)
if(TARGET springbench_microbench)
  add_dependencies(springbench_tests springbench_microbench)  # test_scalar_reference.cpp runs it
endif()
include(GoogleTest)
gtest_discover_tests(springbench_tests DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT 600)

add_subdirectory(layers)

# The Python scripts' tests (tests/python/test_*.py) run with Debian's interpreter, which has numpy,
# h5py and matplotlib.
file(GLOB py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
foreach(py IN LISTS py_tests)
  get_filename_component(name ${py} NAME_WE)
  add_test(NAME py_${name} COMMAND /usr/bin/python3 ${py})
  set_tests_properties(py_${name} PROPERTIES ENVIRONMENT
    "SPRINGBENCH_BINARY=$<TARGET_FILE:springbench>;SPRINGBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR}" TIMEOUT 900)
endforeach()
# perf_ab.sh's own test builds two commits and times them against each other: alone, so that
# no other test shares its cores while it measures.
if(TEST py_test_perf_ab)
  set_tests_properties(py_test_perf_ab PROPERTIES RUN_SERIAL TRUE)
endif()
