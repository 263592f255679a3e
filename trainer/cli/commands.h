// The subcommands of the `dia` program, one file each so that each can grow on its own.
// Each add_* registers its subcommand and its options on the app; the command runs from
// the CLI11 callback and reports failure by throwing std::exception (main prints it and
// exits 1).
#pragma once

#include <CLI/CLI.hpp>

namespace dia::cli {

void add_demo_command(CLI::App& app);       // cmd_demo.cpp      — the embedded default job
void add_pretrain_command(CLI::App& app);   // cmd_pretrain.cpp  — behaviour cloning
void add_demos_command(CLI::App& app);      // cmd_demos.cpp     — scripted demonstrations
void add_plot_paths_command(CLI::App& app); // cmd_plot_paths.cpp — Avoid path plots
void add_plot_flow_command(CLI::App& app);  // cmd_plot_flow.cpp — Kitchen completion flow
void add_finetune_command(CLI::App& app);   // cmd_finetune.cpp  — DPPO / DIA
void add_eval_command(CLI::App& app);       // cmd_eval.cpp
void add_convert_command(CLI::App& app);    // cmd_convert.cpp — actor weights bf16 / fp32
void add_probe_command(CLI::App& app);      // cmd_probe.cpp
void add_gradients_command(CLI::App& app);  // cmd_gradients.cpp
void add_import_d3il_command(CLI::App& app); // cmd_import_d3il.cpp — D3IL pickles -> HDF5
void add_import_dppo_command(CLI::App& app);  // cmd_import_dppo.cpp — DPPO checkpoint -> .dia

}  // namespace dia::cli
