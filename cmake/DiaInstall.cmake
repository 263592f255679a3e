# What `cmake --install` puts under the prefix, for programs that use dia:
#   include/dia.h
#   lib/libdia.so -> libdia.so.<major> -> libdia.so.<version>  (SONAME libdia.so.<major>)
#   lib/cmake/dia/diaConfig.cmake, diaConfigVersion.cmake, diaTargets*.cmake  (dia::dia)
#   lib/pkgconfig/dia.pc
#   bin/dia  (with DIA_BUILD_TRAINER; finds its libdia.so through RUNPATH $ORIGIN/../lib)
#   include/dia_train.h, lib/libdia_train.so*, lib/pkgconfig/dia_train.pc  (with
#     DIA_BUILD_TRAINER: the training ABI; CMake target dia::dia_train, component `train`)
# libdia.so is self-contained (the runtime is linked in statically, only dia_ symbols are
# exported), so neither the CMake package nor dia.pc carries dependencies: a consumer
# needs no Eigen or FlatBuffers. examples/ shows both ways; scripts/test-install.sh
# (ctest install.examples) installs into a temporary prefix and builds and runs them.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set_target_properties(dia_shared PROPERTIES EXPORT_NAME dia)
install(TARGETS dia_shared EXPORT diaTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} NAMELINK_COMPONENT Development
  COMPONENT Runtime)
install(FILES ${PROJECT_SOURCE_DIR}/include/dia.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
  COMPONENT Development)

# The training C ABI (issue 16), with the trainer: include/dia_train.h and libdia_train.so
# (RUNPATH $ORIGIN finds the prefix's libdia.so). In the same CMake package as dia::dia:
# dia::dia_train links dia::dia publicly (its functions take and return dia_policy), and
# its trainer, MuJoCo and yaml-cpp dependencies are private to libdia_train.so, so a
# consumer finds nothing else. find_package(dia COMPONENTS train) fails on a runtime-only
# prefix.
if(TARGET dia_train_shared)
  set_target_properties(dia_train_shared PROPERTIES EXPORT_NAME dia_train)
  install(TARGETS dia_train_shared EXPORT diaTargets
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} NAMELINK_COMPONENT Development
          COMPONENT Runtime)
  install(FILES ${PROJECT_SOURCE_DIR}/include/dia_train.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
          COMPONENT Development)
endif()

set(_dia_cmake_dir ${CMAKE_INSTALL_LIBDIR}/cmake/dia)
install(EXPORT diaTargets NAMESPACE dia:: DESTINATION ${_dia_cmake_dir} COMPONENT Development)
configure_package_config_file(${CMAKE_CURRENT_LIST_DIR}/diaConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/diaConfig.cmake INSTALL_DESTINATION ${_dia_cmake_dir})
# dia.h: a library whose major version differs is not ABI compatible (SOVERSION = major).
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/diaConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMajorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/diaConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/diaConfigVersion.cmake
  DESTINATION ${_dia_cmake_dir} COMPONENT Development)

# dia.pc: absolute paths of this prefix (a relocated tree: pkg-config --define-prefix).
if(IS_ABSOLUTE "${CMAKE_INSTALL_LIBDIR}")
  set(DIA_PC_LIBDIR "${CMAKE_INSTALL_LIBDIR}")
else()
  set(DIA_PC_LIBDIR "\${prefix}/${CMAKE_INSTALL_LIBDIR}")
endif()
if(IS_ABSOLUTE "${CMAKE_INSTALL_INCLUDEDIR}")
  set(DIA_PC_INCLUDEDIR "${CMAKE_INSTALL_INCLUDEDIR}")
else()
  set(DIA_PC_INCLUDEDIR "\${prefix}/${CMAKE_INSTALL_INCLUDEDIR}")
endif()
set(DIA_INSTALL_PREFIX "@DIA_INSTALL_PREFIX@")  # kept for the install step below
# The prefix is known only at install time (cmake --install --prefix P), so each .pc file is
# configured now and finished then.
function(dia_install_pc name)
  set(_in ${CMAKE_CURRENT_BINARY_DIR}/${name}.pc.in.configured)
  configure_file(${CMAKE_CURRENT_LIST_DIR}/${name}.pc.in ${_in} @ONLY)
  install(CODE "
    file(READ \"${_in}\" _pc)
    string(REPLACE \"@DIA_INSTALL_PREFIX@\" \"\${CMAKE_INSTALL_PREFIX}\" _pc \"\${_pc}\")
    file(WRITE \"${CMAKE_CURRENT_BINARY_DIR}/${name}.pc\" \"\${_pc}\")
  " COMPONENT Development)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/${name}.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig
    COMPONENT Development)
endfunction()
dia_install_pc(dia)
# dia_train.pc (with the trainer): -ldia_train, and dia through Requires.
if(TARGET dia_train_shared)
  dia_install_pc(dia_train)
endif()

if(TARGET dia)
  # The program runs from the prefix without LD_LIBRARY_PATH.
  file(RELATIVE_PATH _dia_bin_to_lib ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}
       ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_LIBDIR})
  set_target_properties(dia PROPERTIES INSTALL_RPATH "$ORIGIN/${_dia_bin_to_lib}")
  install(TARGETS dia RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT Runtime)
endif()

# dia_convert (runtime/tools): a controller build without the trainer converts checkpoints
# to bf16 with it (statically linked to the checkpoint code: no rpath needed).
if(TARGET dia_convert)
  install(TARGETS dia_convert RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT Runtime)
endif()

# The installed-package test: install this tree into a temporary prefix, build
# examples/cmake_consumer and examples/c_pkgconfig against it, pip-install the Python
# binding into a venv there, and check all three act identically. Not in the sanitizer
# tree (its libdia needs the ASan runtime in every consumer).
if(DIA_BUILD_TESTS AND TARGET dia)
  # `dia --version` prints libdia's string, which must be CMake's project version (both
  # come from include/dia.h).
  add_test(NAME cli.version COMMAND $<TARGET_FILE:dia> --version)
  string(REPLACE "." "\\." _dia_version_re "${PROJECT_VERSION}")
  set_tests_properties(cli.version PROPERTIES PASS_REGULAR_EXPRESSION "^dia ${_dia_version_re}\n$")
endif()
if(DIA_BUILD_TESTS AND NOT DIA_SANITIZE)
  add_test(NAME install.examples
           COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/test-install.sh ${CMAKE_BINARY_DIR})
  set_tests_properties(install.examples PROPERTIES TIMEOUT 600 LABELS install)
endif()
