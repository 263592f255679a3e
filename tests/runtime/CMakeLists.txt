# Runtime suites: checkpoint I/O and fuzzing (checkpoint.cmake); kernels, sampler, C ABI
# (runtime.cmake). Both run again in the ASan+UBSan tree (scripts/test.sh).
include(${CMAKE_CURRENT_SOURCE_DIR}/checkpoint.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/runtime.cmake)
