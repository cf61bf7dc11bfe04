# A layering test (tests/layers/CMakeLists.txt): preprocesses one-line sources with the include
# directories a layer's target compiles with, and checks that each header of FOUND resolves and
# that each header of MISSING does not ("No such file or directory"): a source of that layer that
# included it would not build.
#   cmake -DCOMPILER=c++ -DLAYER=name -DINCLUDES="dir|dir" -DFOUND="h|h" -DMISSING="h|h" -DWORK=dir
#         -P check_includes.cmake
foreach(var IN ITEMS COMPILER LAYER INCLUDES WORK)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "check_includes.cmake: ${var} is not given")
  endif()
endforeach()
string(REPLACE "|" ";" includes "${INCLUDES}")
string(REPLACE "|" ";" found "${FOUND}")
string(REPLACE "|" ";" missing "${MISSING}")
set(flags "")
foreach(dir IN LISTS includes)
  list(APPEND flags "-I${dir}")
endforeach()
file(MAKE_DIRECTORY "${WORK}")

# Preprocesses `#include "<header>"`; sets rc and out in the caller.
macro(preprocess header)
  string(MAKE_C_IDENTIFIER "${header}" probe_name)
  set(probe "${WORK}/${LAYER}_${probe_name}.cpp")
  file(WRITE "${probe}" "#include \"${header}\"\n")
  execute_process(COMMAND "${COMPILER}" -std=c++17 -E ${flags} "${probe}" -o /dev/null
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
endmacro()

set(failures 0)
foreach(header IN LISTS found)
  preprocess("${header}")
  if(rc EQUAL 0)
    message(STATUS "${LAYER} may include ${header}: found")
  else()
    message(SEND_ERROR "${LAYER} must be able to include ${header}, but:\n${out}")
    math(EXPR failures "${failures} + 1")
  endif()
endforeach()
foreach(header IN LISTS missing)
  preprocess("${header}")
  string(FIND "${out}" "${header}: No such file or directory" at)
  if(NOT rc EQUAL 0 AND NOT at EQUAL -1)
    message(STATUS "${LAYER} may not include ${header}: not found, as it must be")
  elseif(rc EQUAL 0)
    message(SEND_ERROR "${LAYER} can include ${header}: its target's include directories reach a layer "
                       "it must not use:\n  ${INCLUDES}")
    math(EXPR failures "${failures} + 1")
  else()
    message(SEND_ERROR "${LAYER}: preprocessing an include of ${header} failed for another reason:\n${out}")
    math(EXPR failures "${failures} + 1")
  endif()
endforeach()
if(failures GREATER 0)
  message(FATAL_ERROR "${LAYER}: ${failures} include check(s) failed")
endif()
