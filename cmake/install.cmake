# `cmake --install`: the programs in bin/, the report and GPU-host scripts in
# share/springbench/scripts/ with launchers for them in bin/.
# `cmake --build <dir> --target package`: the same tree as springbench-<version>-Linux.tar.gz, with
# every shared library the programs load in lib/ (component runtime_libraries), for a machine with
# no compiler or package registry. Left out are the libraries that must be the host's own: the C
# runtime, the GPU driver and NCCL. The vendor-neutral GL/EGL dispatch (libglvnd) is bundled, since
# a GPU host may have only the driver's vendor libraries.
include(GNUInstallDirs)

set(sb_programs springbench)
foreach(program springbench_microbench springbench_tests)
  if(TARGET ${program})
    list(APPEND sb_programs ${program})
  endif()
endforeach()

# The programs find the bundled libraries beside them. DT_RPATH rather than DT_RUNPATH: the loader
# uses an executable's RPATH for the dependencies of its libraries too (libhdf5's libsz, ...),
# where a RUNPATH serves only the executable's own.
set_target_properties(${sb_programs} PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
foreach(program IN LISTS sb_programs)
  target_link_options(${program} PRIVATE "LINKER:--disable-new-dtags")
endforeach()

list(REMOVE_ITEM sb_programs springbench_tests)
install(TARGETS ${sb_programs} RUNTIME_DEPENDENCY_SET springbench_runtime
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT programs)
if(TARGET springbench_tests)
  # The GPU tests run on the GPU host from the bundle ($SPRINGBENCH_BINARY names the program).
  install(TARGETS springbench_tests RUNTIME_DEPENDENCY_SET springbench_runtime
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tests)
endif()

# Not in a plain `cmake --install` (a system install uses the system's libraries): only in the
# package, or with `cmake --install <dir> --component runtime_libraries`.
install(RUNTIME_DEPENDENCY_SET springbench_runtime
  # The host's own: glibc (its libraries must match its ld.so), the CUDA driver and NVIDIA's
  # GL/EGL/GLX vendor libraries. And NCCL: cuda_multi loads libnccl.so.2 at run time from the host's
  # install where it needs it (backends/cuda_multi/nccl_library.hpp), so nothing links it; the
  # pattern keeps the large library out should anything come to link it again.
  PRE_EXCLUDE_REGEXES
    "^ld-linux" "^linux-vdso"
    "^lib(c|m|dl|pthread|rt|resolv|util|anl|mvec|nsl|BrokenLocale|thread_db)\\.so"
    "^libcuda\\.so" "^libnvidia-" "^libEGL_nvidia" "^libGLX_nvidia" "^libnccl\\.so"
  POST_EXCLUDE_REGEXES "/libcuda\\.so" "/libnvidia-"
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT runtime_libraries EXCLUDE_FROM_ALL)

# The report tools and the GPU-host scripts, as in the source tree's scripts/ (they find each
# other there), and a launcher in bin/ for each command a user types.
set(sb_scripts ${PROJECT_SOURCE_DIR}/scripts)
set(sb_scripts_dest ${CMAKE_INSTALL_DATADIR}/springbench/scripts)
install(PROGRAMS
          ${sb_scripts}/report.py ${sb_scripts}/plot_agreement.py ${sb_scripts}/perf_gate.py
          ${sb_scripts}/timing_tables.py ${sb_scripts}/ncu_summary.py ${sb_scripts}/compare_sweeps.py
          ${sb_scripts}/gpu_session.sh ${sb_scripts}/make_gpu_baseline.sh ${sb_scripts}/perf_ab.sh
        DESTINATION ${sb_scripts_dest} COMPONENT programs)
install(FILES ${sb_scripts}/find_python.sh ${sb_scripts}/paper_tables.csv ${sb_scripts}/safe_io.py
        DESTINATION ${sb_scripts_dest} COMPONENT programs)
install(DIRECTORY ${sb_scripts}/springbench_report DESTINATION ${sb_scripts_dest} COMPONENT programs
        FILES_MATCHING PATTERN "*.py" PATTERN "__pycache__" EXCLUDE)

# sb_launcher(NAME SCRIPT [MODULE...]): bin/NAME runs share/springbench/scripts/SCRIPT, a Python
# script with the first interpreter that has the MODULEs, or a shell script.
function(sb_launcher name script)
  list(JOIN ARGN " " SB_MODULES)
  set(SB_SCRIPT ${script})
  set(SB_NAME ${name})
  configure_file(${PROJECT_SOURCE_DIR}/cmake/install/launcher.sh.in ${PROJECT_BINARY_DIR}/launchers/${name} @ONLY)
  install(PROGRAMS ${PROJECT_BINARY_DIR}/launchers/${name} DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT programs)
endfunction()
sb_launcher(springbench_report report.py numpy h5py matplotlib)
sb_launcher(springbench_plot_agreement plot_agreement.py numpy h5py matplotlib)
sb_launcher(springbench_perf_gate perf_gate.py numpy)
sb_launcher(springbench_gpu_session gpu_session.sh)
# `source bin/springbench_env.sh`: PATH, and the GPU host's EGL and Vulkan vendor files.
install(FILES ${PROJECT_SOURCE_DIR}/cmake/install/springbench_env.sh DESTINATION ${CMAKE_INSTALL_BINDIR}
        COMPONENT programs)
install(FILES ${PROJECT_SOURCE_DIR}/cmake/install/nvidia_icd.json
        DESTINATION ${CMAKE_INSTALL_DATADIR}/springbench COMPONENT programs)

# ---- CPack: one .tar.gz of every component, the runtime libraries included.
set(CPACK_GENERATOR TGZ)
set(CPACK_PACKAGE_NAME springbench)
set(CPACK_PACKAGE_VENDOR springbench)
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "GPU mass-spring benchmark harness")
set(CPACK_ARCHIVE_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_GROUPING ALL_COMPONENTS_IN_ONE)
set(CPACK_COMPONENT_INCLUDE_TOPLEVEL_DIRECTORY ON)  # springbench-<version>-Linux/ in the archive
set(CPACK_COMPONENTS_ALL programs runtime_libraries)
if(TARGET springbench_tests)
  list(APPEND CPACK_COMPONENTS_ALL tests)
endif()
set(CPACK_STRIP_FILES ON)
set(CPACK_SOURCE_GENERATOR "")
include(CPack)
