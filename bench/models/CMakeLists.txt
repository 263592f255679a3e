# bench/models
