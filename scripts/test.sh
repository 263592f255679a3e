#!/usr/bin/env bash
# Installs what is missing, builds, and runs every test (the README's second command;
# .ci/run calls exactly this). Two trees: the release build runs the whole suite, and an
# ASan+UBSan build of the runtime runs the runtime suites again, the checkpoint fuzzer
# among them (issue 2, section 6).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh build
(cd build && ctest --output-on-failure -j "$(nproc)" --timeout 900)
bash scripts/build.sh build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DDIA_SANITIZE=ON \
  -DDIA_BUILD_TRAINER=OFF -DDIA_BUILD_BENCH=OFF
(cd build-asan && ASAN_OPTIONS=detect_leaks=1 ctest --output-on-failure -j "$(nproc)" --timeout 900)
# ---- fuzzing (issue 12): each libFuzzer harness ~30 s from the seed corpora -------------
# (bench/fuzz/ci.sh; docs/RELIABILITY.md). Set DIA_SKIP_FUZZ=1 to skip locally.
if [ "${DIA_SKIP_FUZZ:-0}" != 1 ]; then
  bash bench/fuzz/ci.sh
fi
# ---- end fuzzing ---------------------------------------------------------------------
