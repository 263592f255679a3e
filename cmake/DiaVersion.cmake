# Reads the version from include/dia.h (the one place it is written) into
# DIA_HEADER_VERSION ("major.minor.patch"), before project() so the project takes it.
# A header without the three macros stops the configure with a message naming them.
file(STRINGS ${CMAKE_CURRENT_LIST_DIR}/../include/dia.h _dia_version_lines
     REGEX "^#define DIA_VERSION_(MAJOR|MINOR|PATCH) +[0-9]+ *$")
foreach(_part MAJOR MINOR PATCH)
  set(_dia_${_part} "")
  foreach(_line IN LISTS _dia_version_lines)
    if(_line MATCHES "^#define DIA_VERSION_${_part} +([0-9]+)")
      set(_dia_${_part} ${CMAKE_MATCH_1})
    endif()
  endforeach()
  if(_dia_${_part} STREQUAL "")
    message(FATAL_ERROR "include/dia.h: no '#define DIA_VERSION_${_part} <number>' line; "
                        "the build takes its version from there")
  endif()
endforeach()
set(DIA_HEADER_VERSION ${_dia_MAJOR}.${_dia_MINOR}.${_dia_PATCH})
