// The runtime's status codes: dia_status (include/dia.h) as a C++ enum, value for value by
// construction (each enumerator is defined from its DIA_* constant), so the C ABI converts
// with a cast (bindings/c/dia_c.cpp checks every value with a static_assert). The checkpoint
// loader reports the same enum (checkpoint::LoadStatus is this type).
#pragma once

#include "dia.h"

namespace dia {

enum class Status : int {
  kOk = DIA_OK,
  kNullArgument = DIA_ERR_NULL_ARGUMENT,
  kSizeMismatch = DIA_ERR_SIZE_MISMATCH,
  kNonFinite = DIA_ERR_NON_FINITE,
  kIoError = DIA_ERR_IO,
  kBadCheckpoint = DIA_ERR_BAD_CHECKPOINT,
  kUnsupported = DIA_ERR_UNSUPPORTED,
  kOutOfMemory = DIA_ERR_OUT_OF_MEMORY,
  kInvalidArgument = DIA_ERR_INVALID_ARGUMENT,
  // An anytime act call out of order (act_step before act_begin, ...).
  kCallOrder = DIA_ERR_CALL_ORDER,
  kTrainerFailed = DIA_ERR_TRAINER_FAILED,  // training ABI (include/dia_train.h)
};

}  // namespace dia
