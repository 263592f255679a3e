# bench/models: env steps per second per core for Avoid, Lift and Kitchen, and the VecEnv speed-up
# from 1 to 2 threads, measured in the same run (the ratio is printed at the end).
add_executable(dia_bench_models bench_models.cpp)
target_link_libraries(dia_bench_models PRIVATE dia_models benchmark::benchmark dia_warnings)

# The Avoid return ceiling at a per-axis action bound (models/README.md "Avoid: the return
# ceiling"): a scripted fastest-route controller, and fine-tuned checkpoints against it.
add_library(dia_avoid_scripted STATIC avoid_scripted.h avoid_scripted.cpp)
target_include_directories(dia_avoid_scripted PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(dia_avoid_scripted PUBLIC dia_models PRIVATE dia_warnings)
add_executable(dia_avoid_ceiling avoid_ceiling.cpp)
target_link_libraries(dia_avoid_ceiling PRIVATE dia_avoid_scripted dia_c_abi dia_checkpoint
                      CLI11::CLI11 dia_warnings)
# The scripted controller reaches success without a collision at the demonstrators' cap.
add_test(NAME models.avoid_ceiling COMMAND dia_avoid_ceiling --bound 0.0125 --bounds 0.0125 --top 1
         --require-success)
