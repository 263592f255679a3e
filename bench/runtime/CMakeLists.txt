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

# act_batch at batch 50 split over threads (SessionOptions::threads) against threads = 1 in
# the same run, interleaved (issue 13 item 2; docs/RUNTIME.md "Batch split").
add_executable(dia_bench_batch_threads bench_batch_threads.cpp)
target_link_libraries(dia_bench_batch_threads PRIVATE dia_runtime dia_random_model dia_warnings)
