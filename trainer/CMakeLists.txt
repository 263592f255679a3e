# The trainer: layers with backward passes (nn/), optimisers (optim/), YAML configs
# (config/), HDF5 demonstration datasets (dataset/), BC pre-training (bc/); finetune/
# holds DPPO and DIA; cli/ the dia program.
add_library(dia_trainer STATIC
  nn/layers.h
  nn/layer_norm.h
  nn/param.h
  nn/networks.h
  nn/ddpm_mean.h
  nn/replicas.h
  nn/gemm.h
  nn/gemm.cpp
  optim/adamw.cpp
  optim/scheduler.cpp
  config/config.cpp
  config/network_config.cpp
  config/nearest.cpp  # "did you mean" for config keys and the dia program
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
# The large float products through OpenBLAS (trainer/nn/gemm.h says why and what it changes).
# Only gemm.cpp sees DIA_OPENBLAS; Eigen itself is not switched to BLAS (EIGEN_USE_BLAS), so
# no other code, the runtime's included, changes.
if(DIA_OPENBLAS)
  set(BLA_VENDOR OpenBLAS)
  find_package(BLAS)
  if(NOT BLAS_FOUND)
    message(FATAL_ERROR "DIA_OPENBLAS is on but OpenBLAS was not found: install libopenblas-dev "
                        "(scripts/install-deps.sh does) or configure with -DDIA_OPENBLAS=OFF")
  endif()
  target_compile_definitions(dia_trainer PRIVATE DIA_OPENBLAS=1)
  target_link_libraries(dia_trainer PRIVATE ${BLAS_LIBRARIES})
endif()

add_subdirectory(finetune)
add_subdirectory(cli)
