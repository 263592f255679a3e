cmake_minimum_required(VERSION 3.25)
# One home for the version: include/dia.h's DIA_VERSION_MAJOR/MINOR/PATCH. The project
# version, libdia.so's VERSION and SOVERSION, diaConfigVersion.cmake, dia.pc and
# `dia --version` all derive from it (cmake/DiaVersion.cmake).
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/DiaVersion.cmake)
project(dia VERSION ${DIA_HEADER_VERSION} LANGUAGES C CXX)
include(GNUInstallDirs)  # CMAKE_INSTALL_LIBDIR etc., used by the targets' install interfaces

# One build for both halves. The runtime (runtime/, bindings/c) needs only Eigen and
# FlatBuffers; the trainer and the MuJoCo tasks are optional so a controller build
# stays lean (ARCHITECTURE.md, "The shape").
option(DIA_NATIVE "Compile for this machine's SIMD (-march=native, e.g. AVX-512)" OFF)
option(DIA_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(DIA_BUILD_TRAINER "Build the trainer, the MuJoCo tasks and the dia program" ON)
option(DIA_BUILD_TESTS "Build the GoogleTest suites" ON)
option(DIA_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(DIA_OPENBLAS "Trainer: large matrix products through OpenBLAS (libopenblas-dev)" ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_C_STANDARD 99)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# Portable builds still get AVX2 + FMA: every x86-64 machine this project targets has
# them, and the act path's speed depends on them (issue 2, section 3).
if(DIA_NATIVE)
  set(DIA_SIMD_FLAGS -march=native)
else()
  set(DIA_SIMD_FLAGS -mavx2 -mfma -mf16c)
endif()

# Warnings as errors on our code only: an interface target every dia target links.
# -ffp-contract=off: GCC otherwise fuses a*b+c into an FMA wherever it sees fit, also inside
# Eigen's vector expressions, so results depended on inlining decisions and a change to one
# file could move the last bits of another's arithmetic (and, RL being chaotic, a run's
# final return). Without contraction every expression rounds as written; the hand kernels'
# FMAs are explicit intrinsics and unaffected.
add_library(dia_warnings INTERFACE)
target_compile_options(dia_warnings INTERFACE -Wall -Wextra -Werror -ffp-contract=off ${DIA_SIMD_FLAGS})
if(DIA_NATIVE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12 reports false maybe-uninitialized warnings inside Eigen's AVX-512 GEMM
  # kernels; keep them visible but not fatal in native builds.
  target_compile_options(dia_warnings INTERFACE -Wno-error=maybe-uninitialized
                         -Wno-error=uninitialized)
endif()
if(DIA_SANITIZE)
  target_compile_options(dia_warnings INTERFACE -fsanitize=address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(dia_warnings INTERFACE -fsanitize=address,undefined)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(FlatBuffers REQUIRED)
find_program(FLATC flatc REQUIRED)

enable_testing()
if(DIA_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(DIA_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()

add_subdirectory(runtime)
add_subdirectory(bindings/c)
add_subdirectory(bindings/python)
if(DIA_BUILD_TRAINER)
  find_package(mujoco REQUIRED)
  find_package(HDF5 REQUIRED COMPONENTS C)
  find_package(yaml-cpp REQUIRED)
  find_package(CLI11 REQUIRED)
  find_package(Threads REQUIRED)
  add_subdirectory(models)
  add_subdirectory(trainer)
  add_subdirectory(bindings/train)  # libdia_train.so (include/dia_train.h) over the trainer
endif()
if(DIA_BUILD_TESTS)
  add_subdirectory(tests)
endif()
# The anytime-act control loop (issue 13 item 5): built by default, run by ctest.
add_subdirectory(examples/anytime_controller)
if(DIA_BUILD_BENCH)
  add_subdirectory(bench)
endif()

# cmake --install: dia.h, libdia.so, the CMake package (dia::dia), dia.pc, the dia program;
# and the test that builds examples/ against an installed prefix.
include(cmake/DiaInstall.cmake)
