#!/usr/bin/env bash
# Installs what dia needs from Debian 12's packages, and nothing that is already there.
# Runs as root (the development and CI machines); with sudo otherwise.
#   bash scripts/install-deps.sh            # everything: runtime, trainer, tests, bench, tools
#   bash scripts/install-deps.sh --runtime  # only what a runtime-only build needs
#     (cmake -DDIA_BUILD_TRAINER=OFF -DDIA_BUILD_TESTS=OFF -DDIA_BUILD_BENCH=OFF)
set -euo pipefail
runtime=(
  build-essential cmake ninja-build pkg-config
  libeigen3-dev libflatbuffers-dev flatbuffers-compiler      # runtime
)
pkgs=(
  "${runtime[@]}"
  libgtest-dev libbenchmark-dev                              # tests, bench
  libmujoco-dev libgl-dev libhdf5-dev libyaml-cpp-dev libcli11-dev  # trainer, tasks (MuJoCo's CMake config needs OpenGL)
  libopenblas-dev                                            # trainer's large matrix products (trainer/nn/gemm.h)
  gnuplot-nox                                                # path and learning-curve plots
  python3 python3-numpy python3-flatbuffers                  # the ctypes binding; reading .dia from the schema alone
  clang-14 libclang-rt-14-dev                                # libFuzzer harnesses (bench/fuzz): GCC has no libFuzzer;
                                                             # libclang-rt-14-dev holds the fuzzer/ASan/UBSan runtimes
  util-linux                                                 # flock(1), used by the run-directory lock test
  # A minbase Debian 12 has none of these (scripts/check-fresh.sh finds such gaps):
  python3-venv python3-pip python3-setuptools python3-wheel  # pip-installing bindings/python into a venv (ctest install.examples)
  git ca-certificates                                        # cloning over https; bench scripts stamp results with the commit
  # `dia import-dppo` reads DPPO's torch.save checkpoints and Hydra YAML, and its ctest
  # (tests/dppo) builds and samples DPPO-layout networks in torch. Only the import tool and
  # that test use them (it reports itself skipped without torch); never the runtime, so
  # --runtime leaves them out.
  python3-torch python3-yaml
)
case "${1:-}" in
  "") ;;
  --runtime) pkgs=("${runtime[@]}") ;;
  *) echo "install-deps: unknown argument '$1' (expected --runtime or nothing)" >&2; exit 2 ;;
esac
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
  echo "dia: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
