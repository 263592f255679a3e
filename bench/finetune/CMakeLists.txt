# bench/finetune: dia_bench_finetune, one paper-config fine-tuning iteration per stage
# against its FLOP and env-step bound measured in the same run (issue 10; docs/TRAINER.md).
# The study scripts (run_results.sh, demo_sweep.sh, make_results.py) live here too.
if(TARGET dia_finetune)
  add_executable(dia_bench_finetune bench_finetune.cpp)
  target_link_libraries(dia_bench_finetune PRIVATE dia_finetune dia_random_model dia_warnings)
  target_compile_definitions(dia_bench_finetune PRIVATE DIA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
if(TARGET dia_checkpoint)
  add_executable(dia_checkpoint_diff checkpoint_diff.cpp)
  target_link_libraries(dia_checkpoint_diff PRIVATE dia_checkpoint dia_warnings)
endif()
