# libdia_train.so: the training C ABI (include/dia_train.h) over the fine-tuning trainer.
#
# A library of its own so that libdia.so stays the lean inference runtime: this one links
# the trainer, the MuJoCo tasks (the dia_task_env_* helpers) and yaml-cpp statically or as
# their shared libraries, and libdia.so (DT_NEEDED) for its dia_policy handles. Only the
# dia_trainer_* and dia_task_env_* symbols are exported (hidden visibility + version script).
add_library(dia_train_shared SHARED dia_train.cpp)
set_target_properties(dia_train_shared PROPERTIES
  OUTPUT_NAME dia_train
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
  # libdia.so is found next to this library wherever both are (build tree, prefix).
  BUILD_RPATH "$ORIGIN" INSTALL_RPATH "$ORIGIN"
  LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/dia_train.map)
target_include_directories(dia_train_shared PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                                   $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(dia_train_shared PUBLIC dia_shared PRIVATE dia_finetune dia_warnings)
target_link_options(dia_train_shared PRIVATE
  -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/dia_train.map -Wl,--no-undefined)
