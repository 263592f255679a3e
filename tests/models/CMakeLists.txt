# tests/models: physics sanity, reward/mode semantics, VecEnv determinism, demonstrators
# (test_models, needs only dia_models) and the command line end to end with the HDF5
# round trip (test_models_cli, needs the dia program and the trainer's dataset reader).
add_executable(test_models
  test_avoid.cpp
  test_avoid_d3il.cpp
  test_vec_env.cpp
  test_env_state.cpp
  test_avoid_demos.cpp
  test_lift.cpp
  test_lift_demos.cpp
  test_kitchen.cpp
  test_kitchen_demos.cpp
  test_kitchen_arm.cpp
  test_kitchen_arm_demos.cpp
  test_panda.cpp
  test_arm_control.cpp
)
target_link_libraries(test_models PRIVATE dia_models GTest::gtest_main dia_warnings)
gtest_discover_tests(test_models TEST_PREFIX "models." DISCOVERY_TIMEOUT 60)

add_executable(test_models_cli test_cli.cpp test_import_d3il_cli.cpp test_kitchen_cli.cpp)
target_link_libraries(test_models_cli PRIVATE dia_models dia_trainer dia_random_model
                      GTest::gtest_main dia_warnings)
# The import test writes its D3IL pickles with the system python (Debian's numpy).
find_program(DIA_TEST_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
target_compile_definitions(test_models_cli PRIVATE DIA_BIN="$<TARGET_FILE:dia>"
                           DIA_TEST_PYTHON="${DIA_TEST_PYTHON}" DIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_models_cli dia)
gtest_discover_tests(test_models_cli TEST_PREFIX "models.cli." DISCOVERY_TIMEOUT 60)

# DPPO's avoid mode filter in scripts/import_d3il.py (Python unittest, seconds).
if(DIA_TEST_PYTHON)
  add_test(NAME models.import_d3il_filter
           COMMAND ${DIA_TEST_PYTHON} -m unittest -v test_import_d3il
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/d3il)
endif()
