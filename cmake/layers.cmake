# Layers the build enforces: a target can include only the headers of the libraries it links.
#
# No target has the source root as an include directory. Instead each library exports a folder of
# its own in the build tree, include/<target>/, that holds a link to its source folder (or header)
# under the same relative path: springbench_gl_common's include/springbench_gl_common/backends/gl_common
# links to backends/gl_common. So
#   #include "backends/gl_common/gl_renderer.hpp"
# resolves in the sources of a target that links springbench_gl_common, directly or through a
# PUBLIC dependency, and anywhere else fails to compile ("No such file or directory"). Within a
# folder, sources include their neighbours by file name ("gl_util.hpp"), which the compiler finds
# beside the including file.
#
# sb_export_headers(<target> <path>...): <target> (a library) exports the folders or headers
# <path>..., relative to the source root, to itself and to whoever links it.
function(sb_export_headers target)
  set(root "${PROJECT_BINARY_DIR}/include/${target}")
  foreach(path IN LISTS ARGN)
    if(NOT EXISTS "${PROJECT_SOURCE_DIR}/${path}")
      message(FATAL_ERROR "sb_export_headers(${target}): no ${path} in the source tree")
    endif()
    get_filename_component(parent "${root}/${path}" DIRECTORY)
    file(MAKE_DIRECTORY "${parent}")
    file(CREATE_LINK "${PROJECT_SOURCE_DIR}/${path}" "${root}/${path}" SYMBOLIC)
  endforeach()
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    set(scope INTERFACE)
  else()
    set(scope PUBLIC)
  endif()
  target_include_directories(${target} ${scope} "${root}")
endfunction()
