# The command line as a newcomer meets it (docs/RELIABILITY.md, "Other commands" and
# "Output paths"): what `dia` says about unknown commands and options, numeric options and
# key=value overrides, the one rule for output paths; and --help of every program.
set(_here ${CMAKE_CURRENT_SOURCE_DIR})
if(DIA_BUILD_TRAINER)
  add_test(NAME cli.UnknownArgs COMMAND bash ${_here}/unknown_args.sh $<TARGET_FILE:dia>)
  add_test(NAME cli.NumericOptions
           COMMAND bash ${_here}/numeric_options.sh $<TARGET_FILE:dia> $<TARGET_FILE:make_random_checkpoint>)
  add_test(NAME cli.Overrides COMMAND bash ${_here}/overrides.sh $<TARGET_FILE:dia> ${PROJECT_SOURCE_DIR})
  add_test(NAME cli.OutputPaths
           COMMAND bash ${_here}/output_paths.sh $<TARGET_FILE:dia> $<TARGET_FILE:make_toy_policy>
                   $<TARGET_FILE:make_random_checkpoint>)
  set_tests_properties(cli.UnknownArgs cli.NumericOptions cli.Overrides cli.OutputPaths PROPERTIES TIMEOUT 300)
endif()

# Every program a user or a test runs by hand; WRITER: marks the ones whose first argument
# is the file they write.
set(_programs WRITER:$<TARGET_FILE:make_random_checkpoint> $<TARGET_FILE:anytime_controller>)
if(TARGET dia_convert)
  list(APPEND _programs $<TARGET_FILE:dia_convert>)
endif()
if(TARGET dia_shared)
  list(APPEND _programs $<TARGET_FILE:act_dump>)
endif()
if(DIA_BUILD_TRAINER)
  list(APPEND _programs $<TARGET_FILE:dia> WRITER:$<TARGET_FILE:make_toy_policy> $<TARGET_FILE:train_point>
       $<TARGET_FILE:parity_avoid> $<TARGET_FILE:dppo_act_dump>)
endif()
add_test(NAME cli.HelpOfEveryProgram COMMAND bash ${_here}/help.sh ${_programs})
set_tests_properties(cli.HelpOfEveryProgram PROPERTIES TIMEOUT 120)
