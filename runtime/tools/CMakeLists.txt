# Runtime-side command-line tools (no trainer needed).
# dia_convert: rewrite a checkpoint's actor weights as bf16 or float32 (issue 13 item 3).
add_executable(dia_convert dia_convert.cpp)
target_link_libraries(dia_convert PRIVATE dia_checkpoint dia_warnings)
