// The behaviour-cloning trainer state, saved every train.save_model_freq epochs beside the
// EMA checkpoint so that `dia pretrain --resume RUN_DIR` continues exactly: the run equals
// one that was never interrupted, bit for bit (tests/trainer/test_bc_resume.cpp). A full
// DPPO Avoid pre-training is 5000 epochs; an interrupted one should not start over.
//
// Layout (little-endian, length-prefixed, trainer/finetune/run_state.h's ByteWriter):
// magic "DIA_BC1", completed epoch, optimiser steps so far (the EMA cadence counts them),
// the shuffle and loss-noise streams, the actor's raw weights, AdamW's moments, the EMA
// shadow, the LR scheduler, and every epoch's metrics row.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "runtime/rng.h"
#include "trainer/optim/adamw.h"
#include "trainer/optim/scheduler.h"

namespace dia::bc {

struct EpochStats;

struct BcState {
  int64_t epoch = 0;      // epochs completed
  int64_t cnt_batch = 0;  // optimiser steps completed
  PhiloxStream::State shuffle_rng, noise_rng;
  std::vector<float> weights;  // the actor's parameters, ParamList order
  optim::AdamW::State adam;
  std::vector<float> ema_shadow;
  optim::CosineAnnealingWarmupRestarts::State sched;
  std::vector<double> rows;  // 4 per epoch: epoch, loss, lr, seconds
};

std::vector<uint8_t> encode_bc_state(const BcState& s);
// Throws std::runtime_error naming what is wrong (bad magic, truncated, trailing bytes).
BcState decode_bc_state(const std::vector<uint8_t>& bytes);

// File names inside a run directory's checkpoint/ folder.
std::string bc_state_file(int64_t epoch);  // "bc_state_<epoch>.bin"

}  // namespace dia::bc
