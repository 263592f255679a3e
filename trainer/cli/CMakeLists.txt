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
