# One folder of suites per area; each registers its tests with ctest.
add_subdirectory(runtime)
if(DIA_BUILD_TRAINER)
  add_subdirectory(trainer)
  add_subdirectory(models)
  add_subdirectory(finetune)
endif()
