# examples/anytime_controller: a fixed-rate loop over the anytime act API (issue 13 item 5),
# plain C99 + POSIX against libdia.so. Built in the default build; its ctest runs it briefly
# on a small random checkpoint and checks what it printed and that every chunk it used was
# bit-identical to dia_policy_act. Timing is printed, never asserted (shared CI machines).
add_executable(anytime_controller anytime_controller.c)
set_source_files_properties(anytime_controller.c PROPERTIES
  COMPILE_OPTIONS "-std=c99;-Wall;-Wextra;-Werror;-pedantic")
target_link_libraries(anytime_controller PRIVATE dia_shared m)
if(DIA_SANITIZE)
  target_compile_options(anytime_controller PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(anytime_controller PRIVATE -fsanitize=address,undefined)
endif()

if(DIA_BUILD_TESTS)
  set(_ckpt ${CMAKE_CURRENT_BINARY_DIR}/anytime_avoid.dia)
  add_test(NAME examples.anytime_controller_checkpoint
           COMMAND make_random_checkpoint ${_ckpt} --preset avoid --seed 13)
  set_tests_properties(examples.anytime_controller_checkpoint PROPERTIES FIXTURES_SETUP anytime_ckpt)
  # run_test.sh asserts the exit status, the counts and the printed statistics (never timing).
  add_test(NAME examples.anytime_controller
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/run_test.sh $<TARGET_FILE:anytime_controller> ${_ckpt})
  set_tests_properties(examples.anytime_controller PROPERTIES FIXTURES_REQUIRED anytime_ckpt TIMEOUT 120)
endif()
