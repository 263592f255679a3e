# RL fine-tuning: DPPO and DIA.
