# bench/runtime: sampler latency (batch 1, p50/p99) and batch-50 throughput for the
# paper's four configurations, with the GEMV streaming bound and SGEMM throughput measured
# in the same run (docs/RUNTIME.md has the figures and the command).
add_executable(dia_bench_runtime bench_runtime.cpp)
target_link_libraries(dia_bench_runtime PRIVATE dia_runtime dia_random_model benchmark::benchmark
                      Eigen3::Eigen dia_warnings)

# The anytime act's pieces (begin, one step, end) per configuration: worst-case step time
# for sizing a control loop's per-tick budget (issue 13 item 4; docs/RUNTIME.md).
add_executable(dia_bench_anytime bench_anytime.cpp)
target_link_libraries(dia_bench_anytime PRIVATE dia_runtime dia_random_model dia_warnings)

# Every kernel path this CPU runs (AVX-512, AVX2, generic), forced in one process, at batch
# 1 and 50 on the Avoid and Lift shapes, as ratios to the AVX2 path; --save / --against
# compare two builds (default vs -DDIA_NATIVE=ON; issue 13 item 1, docs/RUNTIME.md).
add_executable(dia_bench_isa bench_isa.cpp)
target_link_libraries(dia_bench_isa PRIVATE dia_runtime dia_random_model dia_warnings)

# act_batch at batch 50 split over threads (SessionOptions::threads) against threads = 1 in
# the same run, interleaved (issue 13 item 2; docs/RUNTIME.md "Batch split").
add_executable(dia_bench_batch_threads bench_batch_threads.cpp)
target_link_libraries(dia_bench_batch_threads PRIVATE dia_runtime dia_random_model dia_warnings)

# bf16 weights against float32 in the same run: action error (max, RMS over 10k
# observations, deterministic) and batch-1 / batch-50 time ratios (issue 13 item 3;
# docs/RUNTIME.md "bf16 weights").
add_executable(dia_bench_bf16 bench_bf16.cpp)
target_link_libraries(dia_bench_bf16 PRIVATE dia_runtime dia_random_model dia_warnings)
