#!/usr/bin/env bash
# Builds the libFuzzer harnesses with Debian's clang 14 (-fsanitize=fuzzer,address,undefined)
# into OUT_DIR (default build-fuzz/): fuzz_checkpoint, fuzz_hdf5, fuzz_config, fuzz_state.
# The project itself builds with GCC; the harnesses compile the few sources they test
# directly, so this needs no second CMake tree. Usage: bench/fuzz/build.sh [OUT_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
out=$(mkdir -p "${1:-$root/build-fuzz}" && cd "${1:-$root/build-fuzz}" && pwd)
CXX=${CXX:-clang++-14}
command -v "$CXX" > /dev/null || { echo "fuzz: $CXX not found (apt-get install clang-14 libclang-rt-14-dev)"; exit 1; }
mkdir -p "$out/generated" "$out/obj"
flatc --cpp --scoped-enums -o "$out/generated" "$root/runtime/checkpoint/dia_checkpoint.fbs"
# -O1 -g: the usual fuzzing trade-off (fast enough, readable reports). The sources get the
# sanitizers and fuzzer coverage; the harness main comes from -fsanitize=fuzzer.
flags=(-std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=fuzzer-no-link,address,undefined
       -fno-sanitize-recover=undefined -ffp-contract=off -mavx2 -mfma -mf16c
       -I"$root" -I"$root/include" -I"$out/generated" -I/usr/include/eigen3 -I/usr/include/hdf5/serial
       -Wall -Wextra)
link=(-fsanitize=fuzzer,address,undefined)
# The kernel paths get their own instruction sets, as in runtime/CMakeLists.txt (issue 13
# item 1: run-time ISA dispatch).
isa_flags() {
  case $1 in
    runtime/kernels_avx512.cpp) echo "-mavx512f -mfma" ;;
    runtime/kernels_avx512bf16.cpp) echo "-mavx512f -mavx512bf16 -mfma" ;;
    runtime/kernels_avx2.cpp) echo "-mavx2 -mfma -mno-avx512f" ;;
    runtime/kernels_generic.cpp) echo "-mno-avx" ;;
  esac
}
compile() {  # compile SRC -> obj/NAME.o (skipped when newer than SRC)
  local src=$1 obj="$out/obj/$(echo "$1" | tr / _).o"
  # shellcheck disable=SC2046  # isa_flags is zero or more words
  if [ ! "$obj" -nt "$root/$src" ]; then "$CXX" "${flags[@]}" $(isa_flags "$src") -c "$root/$src" -o "$obj"; fi
  echo "$obj"
}
# The checkpoint library, one file per job (runtime/checkpoint/CMakeLists.txt), and the
# file I/O it and the trainer's writers share.
io_srcs=(runtime/io/file_io.cpp)
checkpoint_srcs=(runtime/checkpoint/checkpoint_validate.cpp runtime/checkpoint/checkpoint_encode.cpp
                 runtime/checkpoint/checkpoint_decode.cpp runtime/checkpoint/checkpoint_seal.cpp
                 runtime/checkpoint/checkpoint_file.cpp runtime/checkpoint/checkpoint_equal.cpp
                 runtime/checkpoint/checkpoint_bf16.cpp runtime/checkpoint/crc32.cpp "${io_srcs[@]}")
runtime_srcs=("${checkpoint_srcs[@]}" runtime/ddpm.cpp runtime/isa.cpp runtime/kernels.cpp
              runtime/kernels_bf16.cpp runtime/kernels_avx512bf16.cpp
              runtime/kernels_avx512.cpp runtime/kernels_avx2.cpp runtime/kernels_generic.cpp
              runtime/policy.cpp runtime/batch_split.cpp bindings/c/dia_c.cpp)
pids=()
declare -A objs
for s in "${runtime_srcs[@]}" trainer/dataset/robomimic_hdf5.cpp trainer/config/config.cpp trainer/config/nearest.cpp \
         trainer/finetune/run_state.cpp trainer/finetune/trainer_state.cpp trainer/finetune/metrics.cpp \
         bench/fuzz/fuzz_checkpoint.cpp bench/fuzz/fuzz_hdf5.cpp \
         bench/fuzz/fuzz_config.cpp bench/fuzz/fuzz_state.cpp runtime/checkpoint/random_model.cpp \
         bench/fuzz/make_seeds.cpp; do
  # At most FUZZ_JOBS compilers at once (default 2: the CI machine has 2 cores).
  while [ "$(jobs -rp | wc -l)" -ge "${FUZZ_JOBS:-2}" ]; do wait -n; done
  compile "$s" > /dev/null &
  pids+=($!)
  objs[$s]="$out/obj/$(echo "$s" | tr / _).o"
done
for p in "${pids[@]}"; do wait "$p"; done
rt=()
for s in "${runtime_srcs[@]}"; do rt+=("${objs[$s]}"); done
ck=()
for s in "${checkpoint_srcs[@]}"; do ck+=("${objs[$s]}"); done
"$CXX" "${link[@]}" "${objs[bench/fuzz/fuzz_checkpoint.cpp]}" "${rt[@]}" -o "$out/fuzz_checkpoint"
"$CXX" "${link[@]}" "${objs[bench/fuzz/fuzz_hdf5.cpp]}" "${objs[trainer/dataset/robomimic_hdf5.cpp]}" \
  "${objs[runtime/io/file_io.cpp]}" \
  -L/usr/lib/x86_64-linux-gnu/hdf5/serial -lhdf5 -o "$out/fuzz_hdf5"
"$CXX" "${link[@]}" "${objs[bench/fuzz/fuzz_config.cpp]}" "${objs[trainer/config/config.cpp]}" \
  "${objs[trainer/config/nearest.cpp]}" -lyaml-cpp \
  -o "$out/fuzz_config"
state=("${objs[trainer/finetune/run_state.cpp]}" "${objs[trainer/finetune/trainer_state.cpp]}"
       "${objs[trainer/finetune/metrics.cpp]}")
"$CXX" "${link[@]}" "${objs[bench/fuzz/fuzz_state.cpp]}" "${state[@]}" \
  "${objs[runtime/checkpoint/crc32.cpp]}" "${objs[runtime/io/file_io.cpp]}" -o "$out/fuzz_state"
# The seed generator (not a fuzzer; its output is committed in bench/fuzz/corpus/).
"$CXX" -fsanitize=address,undefined "${objs[bench/fuzz/make_seeds.cpp]}" "${objs[runtime/checkpoint/random_model.cpp]}" \
  "${ck[@]}" "${objs[runtime/ddpm.cpp]}" "${state[@]}" \
  -o "$out/make_seeds"
echo "fuzz: harnesses in $out"
