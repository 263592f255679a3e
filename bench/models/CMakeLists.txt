# bench/models: env steps per second per core for Avoid and Lift, and the VecEnv speed-up
# from 1 to 2 threads, measured in the same run (the ratio is printed at the end).
add_executable(dia_bench_models bench_models.cpp)
target_link_libraries(dia_bench_models PRIVATE dia_models benchmark::benchmark dia_warnings)
