# bench/trainer
