# A layering test (tests/layers/CMakeLists.txt): what the include directories cannot see. A quoted
# include is either a neighbour in the same folder ("gl_util.hpp") or a path from the source root
# through a layer's include directory ("core/backend.hpp"); one that climbs out of its folder
# ("../gl_compute/gl_compute.hpp") or names an absolute path would bypass the layers, so none may.
#   cmake -DSOURCE_DIR=<source root> -P scan_includes.cmake
file(GLOB_RECURSE sources RELATIVE "${SOURCE_DIR}"
     "${SOURCE_DIR}/core/*" "${SOURCE_DIR}/cuda/*" "${SOURCE_DIR}/backends/*" "${SOURCE_DIR}/bench/*"
     "${SOURCE_DIR}/tests/*")
list(FILTER sources INCLUDE REGEX "\\.(h|hpp|c|cpp|cu|cuh)$")
set(bad "")
foreach(source IN LISTS sources)
  file(STRINGS "${SOURCE_DIR}/${source}" lines REGEX "^[ \t]*#[ \t]*include[ \t]*\"")
  foreach(line IN LISTS lines)
    string(REGEX REPLACE "^[^\"]*\"([^\"]*)\".*$" "\\1" path "${line}")
    if(path MATCHES "(^|/)\\.\\.?/" OR path MATCHES "^/")
      string(APPEND bad "\n  ${source}: #include \"${path}\"")
    endif()
  endforeach()
endforeach()
list(LENGTH sources count)
if(NOT bad STREQUAL "")
  message(FATAL_ERROR "includes that leave their folder (use the layer's path, e.g. \"core/model.hpp\"):${bad}")
endif()
message(STATUS "${count} sources: every quoted include is a neighbour or a layer path")
