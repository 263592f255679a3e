# The runtime: file I/O (io/), checkpoint I/O (checkpoint/), DDPM math, RNG, inference
# kernels, Policy and Session. Depends on Eigen and FlatBuffers only.
add_subdirectory(io)
add_subdirectory(checkpoint)

add_library(dia_runtime STATIC
  batch_split.cpp
  ddpm.cpp
  kernels.cpp
  policy.cpp
)
# Position independent so libdia.so (bindings/c) can link it; hidden visibility so the
# shared library exports only the dia_ C symbols.
set_target_properties(dia_runtime PROPERTIES POSITION_INDEPENDENT_CODE ON
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
target_include_directories(dia_runtime PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include)
find_package(Threads REQUIRED)  # the batch split's workers (batch_split.cpp)
target_link_libraries(dia_runtime PUBLIC dia_checkpoint Eigen3::Eigen Threads::Threads PRIVATE dia_warnings)
