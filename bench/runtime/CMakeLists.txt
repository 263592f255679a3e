# bench/runtime
