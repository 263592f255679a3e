// Reading, verifying and writing .dia checkpoints (FlatBuffers, schema
// runtime/checkpoint/dia_checkpoint.fbs; format described in docs/CHECKPOINT.md).
//
// The same code serves the runtime (which loads untrusted bytes and must never crash) and
// the trainer (which writes checkpoints and may want to check a model before it writes):
// parse() = FlatBuffers Verifier + CRC-32 + decode + validate(); serialize() refuses a
// model that validate() rejects, so nothing this library writes can fail to load.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "runtime/checkpoint/crc32.h"
#include "runtime/model.h"
#include "runtime/status.h"

namespace dia::checkpoint {

// Written into every file; parse() accepts files whose version is in [1, kSchemaVersion]
// (fields are only ever appended, so an older file is a valid newer one with defaults).
// Version 2 added Activation ELU..Softplus, Mlp.layer_norms, DiffusionMlp.cond_mlp and
// Normalization.obs_scaling (DPPO's networks, `dia import-dppo`); a version-1 file reads as
// a version-2 one without them. Version 3 added Linear.weight_bf16 (bf16 actor weights,
// `dia_convert --weights bf16`); a reader of version 2 refuses such a file as unsupported
// ("schema_version: 3 is newer than this library's 2") instead of misreading it.
constexpr uint32_t kSchemaVersion = 3;

// The oldest schema version that holds `m`: 1 unless it uses a version-2 feature (2) or
// bf16 weights (3). The
// writer stores this, so a model without the new features is written byte for byte as
// before and older readers still load it.
uint32_t required_schema_version(const PolicyModel& m);
// The FlatBuffers file_identifier, at bytes 4..7 of every .dia file.
constexpr char kFileIdentifier[] = "DIA1";
constexpr char kFileExtension[] = "dia";

// Bounds of the semantic checks (docs/CHECKPOINT.md). They exist so that a corrupt or
// hostile file cannot make the loader or a session allocate absurd amounts of memory.
struct Limits {
  static constexpr int32_t kMaxObsDim = 4096;                     // Do
  static constexpr int32_t kMaxActionDim = 1024;                  // Da
  static constexpr int32_t kMaxHorizonSteps = 1024;               // Ta
  static constexpr int32_t kMaxCondSteps = 64;                    // To
  static constexpr int32_t kMaxChunkFloats = 65536;               // Ta*Da
  static constexpr int32_t kMaxObsFloats = 65536;                 // To*Do
  static constexpr int32_t kMaxDenoisingSteps = 10000;            // K
  static constexpr int32_t kMaxTimeDim = 4096;                    // time_dim (even, >= 4)
  static constexpr int32_t kMaxHiddenWidth = 16384;               // every hidden layer width
  static constexpr int32_t kMaxLayers = 256;                      // Linear layers per MLP
  static constexpr int32_t kMaxQHeads = 64;                       // Q ensemble size
  static constexpr uint64_t kMaxTotalFloats = uint64_t{1} << 28;  // all weights, 1 GiB
  static constexpr size_t kMaxTextBytes = size_t{1} << 24;        // each metadata string
  // A file larger than every float and string at its limit (plus 64 MiB of tables) cannot
  // be valid; read_file refuses it from its size before reading a byte (a huge sparse file
  // costs nothing).
  static constexpr uint64_t kMaxFileBytes = kMaxTotalFloats * 4 + (uint64_t{1} << 26);
  // Non-finite guard (issue 12, docs/RELIABILITY.md): every stored float (weights, biases,
  // normalisation bounds, clip values) must have |v| <= kMaxMagnitude. Trained networks hold
  // values of order 1..1e3 and task bounds are physical quantities, so 1e15 never rejects a
  // real model; beyond it, float32 products of a few layers overflow, and +-3.4e38 bounds
  // make max - min infinite. A model inside the bound can still overflow in principle
  // (many large layers), which is why act also checks its outputs (DIA_ERR_NON_FINITE).
  static constexpr float kMaxMagnitude = 1e15f;
};

// The bytes of a .dia file for `model` (schema_version field = kSchemaVersion, whatever
// model.schema_version says). Throws std::invalid_argument with validate()'s message if
// the model is not valid, std::bad_alloc if memory runs out.
std::vector<uint8_t> serialize(const PolicyModel& model);

// Verifies (identifier; FlatBuffers Verifier: bounds, alignment, depth; the CRC-32 of the
// whole buffer), decodes into *out and runs validate(). Returns false with a message naming
// the problem in *error (error may be NULL). Never throws and never crashes, for any bytes
// (NULL data or size 0 give false). Decoding never allocates more than 4x the buffer's
// floats, even for files whose tables share vectors. Any alignment of `data` is accepted
// (a misaligned buffer is copied). On failure *out is unspecified but valid.
bool parse(const void* data, size_t size, PolicyModel* out, std::string* error) noexcept;

// The same as parse(), with the kind of failure as the runtime's one status enum
// (runtime/status.h, value for value dia_status), so the C ABI returns it as it is:
// kBadCheckpoint for a damaged or invalid file, kUnsupported for a valid file of a newer
// schema_version or with an enum value this library does not know, kOutOfMemory when
// allocation fails, kIoError from read_file only. No other value is returned.
using LoadStatus = ::dia::Status;
LoadStatus parse_with_status(const void* data, size_t size, PolicyModel* out,
                             std::string* error) noexcept;
LoadStatus read_file_with_status(const std::string& path, PolicyModel* out,
                                 std::string* error) noexcept;

// Reads the whole file and parse()s it. The message names the path on I/O failure.
// Only a regular file is read (a FIFO, device or directory is refused without blocking),
// and one larger than Limits::kMaxFileBytes is refused before reading (kBadCheckpoint:
// no valid checkpoint is that large). File access is dia::io::read_file.
bool read_file(const std::string& path, PolicyModel* out, std::string* error) noexcept;

// Writes serialize(model) to `path` atomically (dia::io::write_file_atomic): a uniquely
// named temporary file in the same directory, fsync, rename over `path`, fsync of the
// directory. Either the old file or the complete new one is at `path` afterwards, even
// after a crash. Throws std::invalid_argument (bad model) or std::runtime_error naming the
// path (I/O failure; the temporary is removed).
void write_file_atomic(const std::string& path, const PolicyModel& model);

// The semantic checks (shapes agree, values finite, sizes within Limits) on an in-memory
// model; the message names the first failing field, e.g.
// "actor_finetuned.mlp.layers[2].weight: expected 262144 floats, got 100". Used by parse()
// and serialize(); the trainer may call it before writing. error may be NULL.
bool validate(const PolicyModel& model, std::string* error);

// Exact equality of every field, schema_version included (floats compared bitwise, so NaN
// == NaN of the same bits and 0.0 != -0.0), for round-trip tests and resume checks. On
// mismatch, *where (may be NULL) names the first differing field.
bool models_equal(const PolicyModel& a, const PolicyModel& b, std::string* where = nullptr);

// Whether the actors' Linear weights are stored as bf16 (LinearWeights::bf16; validate()
// makes it all of them or none).
bool actor_weights_bf16(const PolicyModel& model);
// `dia_convert --weights bf16`: rounds every weight of both actors' mlp and cond_mlp layers
// to the nearest bf16 (ties to even, runtime/bf16.h) and marks them bf16; biases, LayerNorms,
// the time embedding, normalisation and critics stay float32. The model must be valid first
// (NaN, Inf or |w| > 1e15 are refused with validate()'s message naming the weight, and the
// model is left unchanged); a model already in bf16 is unchanged. Returns false with a
// message if the model was invalid or a weight rounds past the magnitude bound.
bool convert_to_bf16(PolicyModel* model, std::string* error);
// `dia_convert --weights fp32`: marks every actor weight float32 again. Exact: the values in
// memory are already the widened bf16 values. The trainer calls it on a base policy, since it
// trains and writes float32 whatever the file stored.
void convert_to_fp32(PolicyModel* model);
// Reads `in`, converts its actor weights to "bf16" or "fp32" (the two functions above) and
// writes `out` atomically (write_file_atomic). Returns false with a message naming the file
// and the problem; `out` is then untouched. For dia_convert and `dia convert`.
bool convert_file(const std::string& in, const std::string& out, const std::string& weights,
                  std::string* error);

namespace detail {
// For tests and tools only. serialize() without validate(), so tests can produce files that
// are well-formed FlatBuffers but semantically wrong (the loader must reject them).
std::vector<uint8_t> serialize_unchecked(const PolicyModel& model);
// Recomputes Checkpoint.checksum of a buffer that passes the FlatBuffers Verifier (after a
// test mutated it, so the mutation reaches the decoder and the semantic checks). Returns
// false, changing nothing, if the buffer does not verify.
bool reseal(uint8_t* data, size_t size);
// crc32(data, size, crc): CRC-32 (IEEE, as zlib.crc32), declared in crc32.h.
}  // namespace detail

}  // namespace dia::checkpoint
