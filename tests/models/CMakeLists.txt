# tests/models: physics sanity, reward/mode semantics, VecEnv determinism, demonstrators
# (test_models, needs only dia_models) and the command line end to end with the HDF5
# round trip (test_models_cli, needs the dia program and the trainer's dataset reader).
add_executable(test_models
  test_avoid.cpp
  test_vec_env.cpp
  test_env_state.cpp
  test_avoid_demos.cpp
  test_lift.cpp
  test_lift_demos.cpp
)
target_link_libraries(test_models PRIVATE dia_models GTest::gtest_main dia_warnings)
gtest_discover_tests(test_models TEST_PREFIX "models." DISCOVERY_TIMEOUT 60)

add_executable(test_models_cli test_cli.cpp)
target_link_libraries(test_models_cli PRIVATE dia_models dia_trainer dia_random_model
                      GTest::gtest_main dia_warnings)
target_compile_definitions(test_models_cli PRIVATE DIA_BIN="$<TARGET_FILE:dia>")
add_dependencies(test_models_cli dia)
gtest_discover_tests(test_models_cli TEST_PREFIX "models.cli." DISCOVERY_TIMEOUT 60)
