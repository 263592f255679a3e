# tests/trainer: gradient checks and networks (test_nn), optimisers and schedules
# (test_optim), configs (test_config), HDF5 datasets and chunking (test_dataset), BC
# pre-training, trainer/runtime parity and multimodality (test_bc).
add_executable(test_trainer
  test_nn.cpp
  test_optim.cpp
  test_nn_gemm.cpp
  test_config.cpp
  test_dataset.cpp
)
target_link_libraries(test_trainer PRIVATE dia_trainer GTest::gtest_main dia_warnings)
if(DIA_OPENBLAS)  # the build promises OpenBLAS: NnGemm checks that it is the one in use
  target_compile_definitions(test_trainer PRIVATE DIA_TEST_EXPECT_OPENBLAS=1)
endif()
gtest_discover_tests(test_trainer TEST_PREFIX "trainer." DISCOVERY_TIMEOUT 60)

add_executable(test_bc test_bc.cpp test_bc_resume.cpp)
target_link_libraries(test_bc PRIVATE dia_trainer GTest::gtest_main dia_warnings)
target_compile_definitions(test_bc PRIVATE DIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_bc TEST_PREFIX "trainer." DISCOVERY_TIMEOUT 60)

# issue 12: `dia demos` on a full disk, --episodes 0, demo temp-dir leak, plot-paths into a
# missing directory, a FIFO as a checkpoint (through the binary).
if(TARGET dia)
  add_test(NAME trainer.ReliabilityCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reliability_cli.sh $<TARGET_FILE:dia>)
  set_tests_properties(trainer.ReliabilityCli PROPERTIES TIMEOUT 300)
endif()
