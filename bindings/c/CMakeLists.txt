# libdia.so: the C ABI over the runtime (include/dia.h).
#
# dia_c_abi is an OBJECT library so that tests can link the ABI statically too (e.g. the
# allocation-counting test, which must see the runtime's allocations in its own binary);
# dia_shared is the distributable libdia.so. Only dia_ symbols are exported: every object
# is compiled with hidden visibility (DIA_API marks the exports) and a version script
# makes everything else local, including what the static runtime and libstdc++ bring in.
add_library(dia_c_abi OBJECT dia_c.cpp)
set_target_properties(dia_c_abi PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(dia_c_abi PUBLIC ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(dia_c_abi PUBLIC dia_runtime PRIVATE dia_warnings)

add_library(dia_shared SHARED $<TARGET_OBJECTS:dia_c_abi>)
set_target_properties(dia_shared PROPERTIES
  OUTPUT_NAME dia
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dia.map)
# The source include/ when built here, the prefix's include/ when found as dia::dia.
target_include_directories(dia_shared PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(dia_shared PRIVATE dia_runtime dia_warnings)
target_link_options(dia_shared PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/dia.map -Wl,--no-undefined)
