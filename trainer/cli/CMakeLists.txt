add_executable(dia
  main.cpp
  cmd_demo.cpp
  cmd_pretrain.cpp
  cmd_demos.cpp
  cmd_plot_paths.cpp
  cmd_finetune.cpp
  cmd_eval.cpp
  cmd_probe.cpp
)
target_link_libraries(dia PRIVATE dia_trainer CLI11::CLI11 dia_warnings)
# `dia demo` loads its checkpoint through the C ABI, as a controller would (issue 2).
target_link_libraries(dia PRIVATE dia_shared dia_random_model)
# `dia demos` and `dia plot-paths` use the MuJoCo tasks (models/, issue 4).
target_link_libraries(dia PRIVATE dia_models)
# `dia finetune`, `dia eval` and `dia probe` (issue 5).
if(TARGET dia_finetune)
  target_link_libraries(dia PRIVATE dia_finetune)
endif()
