# bench/trainer: BC training throughput (forward + backward + AdamW) for the Avoid and Lift
# actor sizes, against Eigen SGEMM on exactly the GEMMs of one training step, measured in
# the same run (docs/TRAINER.md has the figures and the command).
add_executable(dia_bench_trainer bench_trainer.cpp)
target_link_libraries(dia_bench_trainer PRIVATE dia_trainer benchmark::benchmark dia_warnings)
