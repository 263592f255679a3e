#!/usr/bin/env bash
# Installs what is missing, builds, and runs the main job on its embedded default
# (the README's first command). Extra arguments go to `dia demo`.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install-deps.sh
bash scripts/build.sh build
exec build/bin/dia demo "$@"
