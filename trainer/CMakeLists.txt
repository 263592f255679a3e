# The trainer: layers with backward passes (nn/), optimisers (optim/), YAML configs
# (config/), HDF5 demonstration datasets (dataset/), BC pre-training (bc/); finetune/
# holds DPPO and DIA; cli/ the dia program.
add_library(dia_trainer STATIC
  nn/layers.h
  nn/networks.h
  nn/ddpm_mean.h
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
target_link_libraries(dia_trainer PUBLIC dia_runtime yaml-cpp ${HDF5_C_LIBRARIES} PRIVATE dia_warnings)
target_compile_definitions(dia_trainer PRIVATE DIA_VERSION_STRING="${PROJECT_VERSION}")

add_subdirectory(finetune)
add_subdirectory(cli)
