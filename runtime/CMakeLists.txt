# The runtime: checkpoint I/O (checkpoint/), DDPM math, RNG, inference kernels, Policy and
# Session. Depends on Eigen and FlatBuffers only.
add_subdirectory(checkpoint)

add_library(dia_runtime STATIC
  ddpm.cpp
)
target_include_directories(dia_runtime PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/include)
target_link_libraries(dia_runtime PUBLIC dia_checkpoint Eigen3::Eigen PRIVATE dia_warnings)
