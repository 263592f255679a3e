# Google Benchmark programs; each prints its ratio against a reference measured in the
# same run.
add_subdirectory(runtime)
if(DIA_BUILD_TRAINER)
  add_subdirectory(trainer)
  add_subdirectory(models)
  add_subdirectory(finetune)
endif()
