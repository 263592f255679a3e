# bench/finetune
