# The runtime: file I/O (io/), checkpoint I/O (checkpoint/), DDPM math, RNG, inference
# kernels, Policy and Session. Depends on Eigen and FlatBuffers only.
add_subdirectory(io)
add_subdirectory(checkpoint)
add_subdirectory(tools)

add_library(dia_runtime STATIC
  batch_split.cpp
  ddpm.cpp
  isa.cpp
  kernels.cpp
  kernels_bf16.cpp
  kernels_avx512.cpp
  kernels_avx512bf16.cpp
  kernels_avx2.cpp
  kernels_generic.cpp
  policy.cpp
)
# Run-time ISA dispatch (issue 13 item 1, runtime/kernel_set.h): the three kernel paths are
# compiled with their own instruction sets whatever DIA_SIMD_FLAGS says (these options come
# after it on the command line), so the default build carries the AVX-512 path and a
# -march=native build still has an AVX2-only and an AVX-free path. The rest of the runtime
# keeps DIA_SIMD_FLAGS.
set_source_files_properties(kernels_avx512.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-mfma")
set_source_files_properties(kernels_avx512bf16.cpp PROPERTIES COMPILE_OPTIONS "-mavx512f;-mavx512bf16;-mfma")
set_source_files_properties(kernels_avx2.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mfma;-mno-avx512f")
set_source_files_properties(kernels_generic.cpp PROPERTIES COMPILE_OPTIONS "-mno-avx")
# Position independent so libdia.so (bindings/c) can link it; hidden visibility so the
# shared library exports only the dia_ C symbols.
set_target_properties(dia_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(dia_runtime PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)  # the batch split's workers (batch_split.cpp)
target_link_libraries(dia_runtime PUBLIC dia_checkpoint Eigen3::Eigen Threads::Threads PRIVATE dia_warnings)
