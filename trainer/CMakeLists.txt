# The trainer: layers with backward passes (nn/), optimisers (optim/), YAML configs
# (config/), HDF5 demonstration datasets (dataset/), BC pre-training (bc/); finetune/
# holds DPPO and DIA; cli/ the dia program.
add_library(dia_trainer STATIC
  nn/layers.h
  nn/networks.h
  nn/ddpm_mean.h
  nn/replicas.h
  optim/adamw.cpp
  optim/scheduler.cpp
  config/config.cpp
  dataset/robomimic_hdf5.cpp
  dataset/sequence.cpp
  bc/bc.cpp
  bc/bc_state.cpp
  finetune/run_state.cpp  # byte codec and atomic writes, shared by the BC and fine-tuning states
)
target_include_directories(dia_trainer PUBLIC ${PROJECT_SOURCE_DIR})
target_include_directories(dia_trainer SYSTEM PUBLIC ${HDF5_INCLUDE_DIRS})
target_link_libraries(dia_trainer PUBLIC dia_runtime dia_io yaml-cpp ${HDF5_C_LIBRARIES} PRIVATE dia_warnings)
target_compile_definitions(dia_trainer PRIVATE DIA_VERSION_STRING="${PROJECT_VERSION}")
# Eigen's GEMM packs both operands into blocks of up to ~1 MB for the trainer's layer sizes
# (kc x mc and kc x nc, from the cache sizes) and heap-allocates them on every product above
# this limit (default 128 KB): two malloc/free pairs per layer per pass. 2 MiB keeps them on
# the stack (alloca; the pages stay mapped) for widths up to ~1500, which the allocation test
# (tests/finetune, FinetuneAlloc) checks. PUBLIC: every user of the layers must agree on it.
target_compile_definitions(dia_trainer PUBLIC EIGEN_STACK_ALLOCATION_LIMIT=2097152)

add_subdirectory(finetune)
add_subdirectory(cli)
