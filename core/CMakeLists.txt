# core: the model, the physics, the integrators, the Backend interface, scenarios, the HDF5 file
# and the environment record. Includes only core/ (and its third-party libraries).
file(GLOB scenario_files CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/bench/scenarios/*.json)
sb_embed_files(embedded_scenarios_cpp embedded_scenarios core/embedded.hpp ${scenario_files})

add_library(springbench_core STATIC
  backend.cpp environment.cpp h5.cpp integrators.cpp model.cpp results_file.cpp scenario.cpp
  ${embedded_scenarios_cpp})
add_dependencies(springbench_core sb_build_info)
sb_export_headers(springbench_core core)
target_include_directories(springbench_core PRIVATE ${PROJECT_BINARY_DIR}/generated)
target_include_directories(springbench_core SYSTEM PUBLIC ${HDF5_C_INCLUDE_DIRS} ${HDF5_INCLUDE_DIRS})
target_compile_definitions(springbench_core PUBLIC ${HDF5_C_DEFINITIONS})
target_link_libraries(springbench_core PUBLIC ${HDF5_C_LIBRARIES} nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX)
