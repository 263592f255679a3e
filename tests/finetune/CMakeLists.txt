# tests/finetune: the estimators, the PPO math and (with the trainer) the DPPO/DIA loop.
add_executable(test_finetune_math
  test_advantages.cpp
  test_ppo_math.cpp
  test_logprob.cpp
  test_reward_scaler.cpp
)
target_link_libraries(test_finetune_math PRIVATE dia_finetune_math GTest::gtest_main dia_warnings)
gtest_discover_tests(test_finetune_math TEST_PREFIX "finetune." DISCOVERY_TIMEOUT 60)

if(TARGET dia_finetune)
  add_executable(test_finetune_loop test_finetune_loop.cpp test_metrics.cpp test_ppo_update.cpp test_q_update.cpp
                                    test_chunked_actor.cpp
                                    test_trainer_state.cpp test_evaluate.cpp test_run_state.cpp test_probe.cpp)
  target_link_libraries(test_finetune_loop PRIVATE dia_finetune dia_random_model GTest::gtest_main dia_warnings)
  # The BC fixture cache (ft_test_util.h) lives in the build tree, never in the source tree.
  target_compile_definitions(test_finetune_loop PRIVATE DIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             DIA_TEST_FIXTURE_DIR="${CMAKE_BINARY_DIR}/test-fixtures")
  gtest_discover_tests(test_finetune_loop TEST_PREFIX "finetune." DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 600)
endif()

if(TARGET dia AND TARGET dia_finetune)
  add_test(NAME finetune.ResumeCliFreshProcess
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/resume_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.ResumeCliFreshProcess PROPERTIES TIMEOUT 600)
  # Without reset_at_iteration, 30-step episodes straddle the 100-step iterations: the
  # resumed process continues the saved envs mid-episode (VecEnv state in the trainer state).
  add_test(NAME finetune.ResumeCliFreshProcessNoResetAtIteration
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/resume_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR}
                   env.reset_at_iteration=false env.max_episode_steps=30)
  set_tests_properties(finetune.ResumeCliFreshProcessNoResetAtIteration PROPERTIES TIMEOUT 600)
  # issue 12: existing runs, locks, state checksums, effective config, bad logdirs.
  add_test(NAME finetune.RunDirCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/rundir_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.RunDirCli PROPERTIES TIMEOUT 600)
  add_test(NAME finetune.ProbeCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/probe_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.ProbeCli PROPERTIES TIMEOUT 600)
  add_test(NAME finetune.LiftConfigsCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/lift_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.LiftConfigsCli PROPERTIES TIMEOUT 600)
  add_test(NAME finetune.KitchenConfigsCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kitchen_cli.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.KitchenConfigsCli PROPERTIES TIMEOUT 600)
  add_test(NAME finetune.KitchenRunnerMilestonesCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kitchen_runner_cli.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.KitchenRunnerMilestonesCli PROPERTIES TIMEOUT 120)
  add_test(NAME finetune.ResultsKitchenOnlyCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/results_kitchen_only.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.ResultsKitchenOnlyCli PROPERTIES TIMEOUT 60)
  add_test(NAME finetune.KitchenResultsCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/kitchen_results.sh ${PROJECT_SOURCE_DIR})
  set_tests_properties(finetune.KitchenResultsCli PROPERTIES TIMEOUT 60)
  add_test(NAME finetune.ConvertCli
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/convert_cli.sh $<TARGET_FILE:dia> $<TARGET_FILE:dia_convert>
                   $<TARGET_FILE:make_random_checkpoint>)
endif()

if(TARGET dia_finetune)
  # Its own binary: it replaces operator new and malloc (alloc_hooks.h).
  add_executable(test_finetune_alloc test_finetune_alloc.cpp)
  target_link_libraries(test_finetune_alloc PRIVATE dia_finetune GTest::gtest_main dia_warnings)
  target_compile_definitions(test_finetune_alloc PRIVATE DIA_TEST_FIXTURE_DIR="${CMAKE_BINARY_DIR}/test-fixtures")
  gtest_discover_tests(test_finetune_alloc TEST_PREFIX "finetune." DISCOVERY_TIMEOUT 60
                       PROPERTIES TIMEOUT 300)
endif()
