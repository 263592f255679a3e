# The trainer: layers with backward passes, optimisers, datasets, BC; finetune/ holds DPPO
# and DIA; cli/ the dia program.
add_library(dia_trainer STATIC
  dataset/robomimic_hdf5.h
)
set_target_properties(dia_trainer PROPERTIES LINKER_LANGUAGE CXX)
target_include_directories(dia_trainer PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_trainer PUBLIC dia_runtime PRIVATE dia_warnings)

add_subdirectory(finetune)
add_subdirectory(cli)
