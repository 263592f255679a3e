# tests/finetune
