# tests/trainer
