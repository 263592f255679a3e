#!/usr/bin/env bash
# The issue 13 "Done when" bench: one run printing, per configuration (Avoid, Lift: the
# paper's shapes, random weights), the time of one act in the default build (run-time ISA
# dispatch, its best fp32 path), the -DDIA_NATIVE=ON build (-march=native, same path), the
# default build with bf16 weights (its best bf16 path) and the batch split (threads = 2).
# A native build is a separate binary, so this script runs the programs of both builds back
# to back and joins their outputs into one table:
#   bench/runtime/combined_bench.sh DEFAULT_BUILD_DIR NATIVE_BUILD_DIR [SECONDS]
# e.g. scripts/build.sh build; scripts/build.sh build-native -DDIA_NATIVE=ON;
#      bench/runtime/combined_bench.sh build build-native 2
# Figures: thread-CPU medians per call (batch 1) or per chain (batch 50) from
# dia_bench_isa / dia_bench_bf16, and for the split the wall time per chain from
# dia_bench_batch_threads (its CPU time is spread over two threads). Ratios: native and
# bf16 against the default build's fp32 figure measured in the same program run (bf16:
# dia_bench_bf16's own fp32 row), the split against its own threads = 1 wall time. The raw outputs of the four programs
# are printed first. Nothing here asserts a time.
set -euo pipefail
def=${1:?usage: combined_bench.sh DEFAULT_BUILD_DIR NATIVE_BUILD_DIR [SECONDS]}
nat=${2:?usage: combined_bench.sh DEFAULT_BUILD_DIR NATIVE_BUILD_DIR [SECONDS]}
sec=${3:-2}
for b in "$def/bin/dia_bench_isa" "$def/bin/dia_bench_bf16" "$def/bin/dia_bench_batch_threads" \
         "$nat/bin/dia_bench_isa"; do
  [ -x "$b" ] || { echo "combined_bench: $b not built" >&2; exit 2; }
done
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "load before: $(cut -d' ' -f1-3 /proc/loadavg)"
"$def/bin/dia_bench_isa" --label default --seconds "$sec" --isa avx512 --isa avx2 \
  --save "$tmp/default.txt" | tee "$tmp/default.out"
"$nat/bin/dia_bench_isa" --label native --seconds "$sec" --isa avx512 --isa avx2 \
  --save "$tmp/native.txt" --against "$tmp/default.txt" | tee "$tmp/native.out"
"$def/bin/dia_bench_bf16" --seconds "$sec" --observations 1000 --save "$tmp/bf16.txt" | tee "$tmp/bf16.out"
"$def/bin/dia_bench_batch_threads" --seconds "$sec" --threads 1,2 --config avoid,lift \
  | tee "$tmp/split.out"
echo "load after: $(cut -d' ' -f1-3 /proc/loadavg)"
# One table. Best fp32 path = avx512 if this CPU has it, else avx2 (avx512bf16 runs the
# avx512 fp32 kernels); best bf16 mode = dpbf16 (avx512bf16) if present, else emulated.
awk -v def="$tmp/default.txt" -v nat="$tmp/native.txt" -v bf="$tmp/bf16.txt" -v sp="$tmp/split.out" '
  BEGIN {
    while ((getline l < def) > 0) { split(l, f, " "); d1[f[1] " " f[2]] = f[3]; d50[f[1] " " f[2]] = f[4] }
    while ((getline l < nat) > 0) { split(l, f, " "); n1[f[1] " " f[2]] = f[3]; n50[f[1] " " f[2]] = f[4] }
    while ((getline l < bf) > 0) { split(l, f, " "); b1[f[1] " " f[2]] = f[3]; b50[f[1] " " f[2]] = f[4] }
    cfg = ""
    while ((getline l < sp) > 0) {
      if (l ~ /^(avoid|lift|square|one-leg)/) { split(l, f, " "); cfg = f[1] }
      else if (cfg != "" && l ~ /^ +1 /) { split(l, f, " "); s1w[cfg] = f[5] }
      else if (cfg != "" && l ~ /^ +2 /) { split(l, f, " "); s50[cfg] = f[5] }
    }
    printf("\n%-6s %-5s | %10s | %10s %6s | %10s %6s | %10s %6s | %11s %6s\n", "config", "batch",
           "default us", "native us", "ratio", "bf16 us", "ratio", "bf16emu us", "ratio",
           "split x2 us", "ratio")
    n = split("avoid lift", cs, " ")
    for (i = 1; i <= n; ++i) {
      c = cs[i]; p = (c " avx512") in d1 ? "avx512" : "avx2"
      m = (c " bf16dp") in b1 ? "bf16dp" : "bf16emu"
      # bf16 ratios are taken within dia_bench_bf16 (its fp32 row), then applied here.
      r1 = b1[c " " m] / b1[c " fp32"]; r50 = b50[c " " m] / b50[c " fp32"]
      e = "bf16emu"; q1 = b1[c " " e] / b1[c " fp32"]; q50 = b50[c " " e] / b50[c " fp32"]
      printf("%-6s %-5s | %10.1f | %10.1f %6.3f | %10.1f %6.3f | %10.1f %6.3f | %11s %6s\n", c, "1",
             d1[c " " p], n1[c " " p], n1[c " " p] / d1[c " " p], b1[c " " m], r1, b1[c " " e], q1,
             "-", "-")
      printf("%-6s %-5s | %10.2f | %10.2f %6.3f | %10.2f %6.3f | %10.2f %6.3f | %11.2f %6.3f\n", c,
             "50/ch", d50[c " " p], n50[c " " p], n50[c " " p] / d50[c " " p], b50[c " " m], r50,
             b50[c " " e], q50, s50[c], s50[c] / s1w[c])
    }
    print "default/native: thread-CPU medians of the best fp32 path (dia_bench_isa); bf16: the"
    print "CPU native bf16 mode (dpbf16 on avx512bf16, else emulated), bf16emu: the emulated one"
    print "(dia_bench_bf16), both as ratios to its own fp32 row of the same run; split x2:"
    print "wall time per chain with threads = 2 (dia_bench_batch_threads), ratio to its threads = 1"
    print "wall time of the same run (wall time: on a loaded machine it measures the scheduler)."
  }'
