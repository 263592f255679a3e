#!/usr/bin/env bash
# CI step (scripts/test.sh): every libFuzzer harness for FUZZ_SECONDS (default 25; with the ~1 min clean build of the harnesses the step stays under 3 min on 2 cores) from
# the seed corpora. Fails on any crash, sanitizer report or harness assertion.
set -euo pipefail
exec bash "$(dirname "$0")/run.sh" -t "${FUZZ_SECONDS:-25}" "$@"
