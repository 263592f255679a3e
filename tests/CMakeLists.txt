# One folder of suites per area; each registers its tests with ctest.
add_subdirectory(runtime)
if(DIA_BUILD_TRAINER)
  add_subdirectory(trainer)
  add_subdirectory(models)
  add_subdirectory(finetune)
  add_subdirectory(train_abi)
  add_subdirectory(dppo)  # dia import-dppo (issue 11 item 4)
  add_subdirectory(oracle)  # the authors' DIA update against numpy
endif()
add_subdirectory(cli)  # the command line and --help of every program

# The README's first command runs `dia demo`; run it here too (in a scratch directory, so
# the embedded configs are what it uses) so CI proves it, BC and DIA lines included.
if(DIA_BUILD_TRAINER)
  set(_demo_dir ${CMAKE_CURRENT_BINARY_DIR}/demo_run)
  file(MAKE_DIRECTORY ${_demo_dir})
  add_test(NAME cli.demo COMMAND $<TARGET_FILE:dia> demo --out ${_demo_dir}/runs/demo --calls 50
           WORKING_DIRECTORY ${_demo_dir})
  set_tests_properties(cli.demo PROPERTIES TIMEOUT 600
    PASS_REGULAR_EXPRESSION "behaviour cloning : return.*after DIA         : return.*deterministic +50 chains")
  # An override of the method shows in the labels (2 iterations: only the labels are checked).
  add_test(NAME cli.demo_dppo_labels COMMAND $<TARGET_FILE:dia> demo --out ${_demo_dir}/runs/demo_dppo --calls 5
           method=dppo train.n_train_itr=2 WORKING_DIRECTORY ${_demo_dir})
  set_tests_properties(cli.demo_dppo_labels PROPERTIES TIMEOUT 600
    PASS_REGULAR_EXPRESSION "DPPO fine-tuning demo.*after DPPO        : return"
    FAIL_REGULAR_EXPRESSION "after DIA")
endif()

# The README's C and Python examples, compiled and run as printed (tests/readme).
# The system python (Debian's numpy), as the Python binding's tests use. Not in the
# sanitizer tree: a user's uninstrumented program cannot load an ASan libdia (the runtime
# must come first), and the plain tree runs the examples as a user would.
find_program(DIA_SYSTEM_PYTHON NAMES python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(TARGET dia_shared AND DIA_SYSTEM_PYTHON AND NOT DIA_SANITIZE)
  add_test(NAME readme.Examples
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/readme/readme_examples.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:dia_shared> $<TARGET_FILE:make_random_checkpoint> ${DIA_SYSTEM_PYTHON})
  set_tests_properties(readme.Examples PROPERTIES TIMEOUT 120)
endif()

# scripts/check-fresh.sh's removal of chroots left by killed runs (CI's fresh-machine step).
add_test(NAME scripts.check_fresh_clean
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scripts/check_fresh_clean.sh
                 ${PROJECT_SOURCE_DIR}/scripts/check-fresh.sh)
set_tests_properties(scripts.check_fresh_clean PROPERTIES TIMEOUT 60 SKIP_RETURN_CODE 77)
