# `dia import-dppo` (issue 11 item 4): DPPO-layout checkpoints built and saved with torch,
# imported, and sampled against a torch reference (test_import_dppo.py). torch is Debian's
# python3-torch, needed only here (scripts/install-deps.sh); without it the test reports
# itself skipped (exit 77) rather than failing.
add_executable(dppo_act_dump dppo_act_dump.cpp)
target_link_libraries(dppo_act_dump PRIVATE dia_runtime dia_warnings)
target_include_directories(dppo_act_dump PRIVATE ${PROJECT_SOURCE_DIR})

add_executable(dia_dppo_feature_tests test_dppo_features.cpp)
target_link_libraries(dia_dppo_feature_tests PRIVATE dia_runtime dia_random_model GTest::gtest_main dia_warnings)
target_include_directories(dia_dppo_feature_tests PRIVATE ${PROJECT_SOURCE_DIR})
gtest_discover_tests(dia_dppo_feature_tests TEST_PREFIX "dppo." DISCOVERY_TIMEOUT 60)

find_program(DIA_DPPO_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(DIA_DPPO_PYTHON AND NOT DIA_SANITIZE)
  add_test(NAME dppo.import_matches_torch
           COMMAND ${DIA_DPPO_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_import_dppo.py)
  set_tests_properties(dppo.import_matches_torch PROPERTIES
    TIMEOUT 900 SKIP_RETURN_CODE 77
    ENVIRONMENT "DIA_PROGRAM=$<TARGET_FILE:dia>;DIA_DPPO_ACT_DUMP=$<TARGET_FILE:dppo_act_dump>;PYTHONDONTWRITEBYTECODE=1")
endif()
