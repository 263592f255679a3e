#!/usr/bin/env bash
# The installed-package test (ctest install.examples; scripts/check-fresh.sh runs it too):
#   bash scripts/test-install.sh BUILD_DIR [CHECKPOINT.dia]
# installs BUILD_DIR into a temporary prefix (a venv, so the Python module can be pip-
# installed into the same prefix) and checks, failing with a message naming what is wrong:
#   - the layout: include/dia.h, libdia.so with SONAME libdia.so.<major> and its version,
#     lib/cmake/dia/diaConfig.cmake + diaConfigVersion.cmake, lib/pkgconfig/dia.pc,
#     bin/dia when the trainer was built;
#   - examples/cmake_consumer (find_package, dia::dia) and examples/c_pkgconfig (a plain
#     Makefile with pkg-config) build against the prefix and act on a checkpoint;
#   - with the trainer: include/dia_train.h, libdia_train.so and lib/pkgconfig/dia_train.pc
#     are installed and diaTargets.cmake has dia::dia_train; examples/train_c builds
#     against the prefix with its Makefile (pkg-config dia_train) and with CMake
#     (find_package(dia COMPONENTS train), dia::dia_train), and both fine-tune alike;
#   - `pip install --no-build-isolation --no-index ./bindings/python` into the venv gives a
#     `dia` module that finds the prefix's libdia by itself and acts; with the trainer, it
#     finds the prefix's libdia_train too and dia.Trainer runs examples/train_python with
#     no environment variable naming either library;
#   - C, C++ and Python print bit-identical deterministic and exploring actions;
#   - one version everywhere: include/dia.h, CMake's project version, libdia's
#     dia_version_string(), `dia --version`, dia.pc, diaConfigVersion.cmake, the Python
#     package metadata.
# Nothing is written outside the temporary directory (the sources are copied there).
set -euo pipefail
[ $# -eq 1 ] || [ $# -eq 2 ] || { echo "usage: $0 BUILD_DIR [CHECKPOINT.dia]" >&2; exit 2; }
src=$(cd "$(dirname "$0")/.." && pwd)
build=$(cd "$1" && pwd)
fail() { echo "test-install: FAIL: $*" >&2; exit 1; }
unset DIA_LIBRARY DIA_TRAIN_LIBRARY PYTHONPATH LD_LIBRARY_PATH PKG_CONFIG_PATH CMAKE_PREFIX_PATH

tmp=$(mktemp -d "${TMPDIR:-/tmp}/dia-install.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

version=$(sed -n 's/^CMAKE_PROJECT_VERSION:[A-Z]*=//p' "$build/CMakeCache.txt")
[ -n "$version" ] || fail "$build/CMakeCache.txt has no CMAKE_PROJECT_VERSION (not a configured dia tree?)"
major=${version%%.*}
hdr=$(sed -n 's/^#define DIA_VERSION_\(MAJOR\|MINOR\|PATCH\) \+\([0-9]\+\).*/\2/p' "$src/include/dia.h" | paste -sd.)
[ "$hdr" = "$version" ] || fail "include/dia.h says $hdr, CMake's project version is $version"

# 1. A prefix that is also a venv (system site packages: Debian's numpy, setuptools and
#    wheel). Debian's python3, not whichever comes first on PATH (DIA_PYTHON overrides).
python=${DIA_PYTHON:-/usr/bin/python3}
[ -x "$python" ] || fail "no $python (Debian: python3; or set DIA_PYTHON)"
prefix=$tmp/prefix
"$python" -m venv --system-site-packages "$prefix" ||
  fail "python3 -m venv failed (Debian: python3-venv, in scripts/install-deps.sh)"
cmake --install "$build" --prefix "$prefix" >"$tmp/install.log" || { cat "$tmp/install.log"; fail "cmake --install"; }

export PKG_CONFIG_PATH=$prefix/lib/pkgconfig
pkg-config --exists dia || fail "no dia.pc under $prefix/lib/pkgconfig"
libdir=$(pkg-config --variable=libdir dia)
[ "$(pkg-config --modversion dia)" = "$version" ] || fail "dia.pc version $(pkg-config --modversion dia) != $version"
for f in include/dia.h lib/cmake/dia/diaConfig.cmake lib/cmake/dia/diaConfigVersion.cmake lib/cmake/dia/diaTargets.cmake; do
  [ -f "$prefix/$f" ] || fail "not installed: $f"
done
cmp -s "$prefix/include/dia.h" "$src/include/dia.h" || fail "installed dia.h differs from include/dia.h"
[ -f "$libdir/libdia.so.$version" ] || fail "not installed: $libdir/libdia.so.$version"
[ "$(readlink "$libdir/libdia.so")" = "libdia.so.$major" ] || fail "libdia.so is not a link to libdia.so.$major"
[ "$(readlink "$libdir/libdia.so.$major")" = "libdia.so.$version" ] || fail "libdia.so.$major is not a link to libdia.so.$version"
soname=$(objdump -p "$libdir/libdia.so.$version" | awk '$1 == "SONAME" { print $2 }')
[ "$soname" = "libdia.so.$major" ] || fail "SONAME is '$soname', expected libdia.so.$major"
grep -q "PACKAGE_VERSION \"$version\"" "$prefix/lib/cmake/dia/diaConfigVersion.cmake" ||
  fail "diaConfigVersion.cmake does not say $version"
echo "test-install: layout under $prefix ok (libdia $version, SONAME $soname)"

# 2. A checkpoint to act on: the installed program writes a random-weight Avoid policy
#    (it must run from the prefix by itself), else the test tool of the build tree, else
#    the one given (a runtime-only tree has neither).
ckpt=$tmp/policy.dia
if grep -q '^DIA_BUILD_TRAINER:BOOL=ON' "$build/CMakeCache.txt"; then
  [ -x "$prefix/bin/dia" ] || fail "trainer built but bin/dia not installed"
  [ "$("$prefix/bin/dia" --version)" = "dia $version" ] ||
    fail "'dia --version' printed '$("$prefix/bin/dia" --version)', expected 'dia $version'"
  "$prefix/bin/dia" demo --runtime-only --calls 1 --keep "$ckpt" >"$tmp/demo.log" ||
    { cat "$tmp/demo.log"; fail "installed dia demo --runtime-only"; }
  grep -q "^dia $version: wrote" "$tmp/demo.log" || fail "installed dia demo did not report libdia $version"
elif [ -e "$prefix/bin/dia" ]; then
  fail "bin/dia installed by a tree without the trainer"
fi
if [ $# -eq 2 ]; then
  [ -f "$2" ] || fail "no checkpoint $2"
  cp "$2" "$ckpt"
elif [ ! -f "$ckpt" ]; then
  [ -x "$build/bin/make_random_checkpoint" ] ||
    fail "nothing to write a checkpoint with (build the trainer or the tests, or pass one)"
  "$build/bin/make_random_checkpoint" "$ckpt" --preset avoid --seed 1 >/dev/null
fi

# 3. The CMake consumer.
cmake -S "$src/examples/cmake_consumer" -B "$tmp/cmake_consumer" -DCMAKE_PREFIX_PATH="$prefix" \
  -DCMAKE_BUILD_TYPE=Release >"$tmp/cc.log" 2>&1 || { cat "$tmp/cc.log"; fail "examples/cmake_consumer: configure"; }
cmake --build "$tmp/cmake_consumer" >>"$tmp/cc.log" 2>&1 || { cat "$tmp/cc.log"; fail "examples/cmake_consumer: build"; }
"$tmp/cmake_consumer/dia_act_cpp" "$ckpt" >"$tmp/out_cpp" || fail "examples/cmake_consumer: run"

# 4. The pkg-config consumer (copied: make builds next to its Makefile).
cp -r "$src/examples/c_pkgconfig" "$tmp/c_pkgconfig"
make -s -C "$tmp/c_pkgconfig" >"$tmp/pc.log" 2>&1 || { cat "$tmp/pc.log"; fail "examples/c_pkgconfig: make"; }
"$tmp/c_pkgconfig/dia_act_c" "$ckpt" >"$tmp/out_c" || fail "examples/c_pkgconfig: run"

# 4b. The training ABI (include/dia_train.h, libdia_train.so, dia_train.pc, dia::dia_train;
#     trainer builds only): examples/train_c built against the prefix twice, with its
#     Makefile (pkg-config dia_train) and with its CMakeLists.txt (find_package(dia
#     COMPONENTS train), dia::dia_train), each run at toy size on a toy-shaped base policy
#     from the build tree's make_toy_policy; the two fine-tuned policies are identical.
if [ -x "$prefix/bin/dia" ]; then
  for f in include/dia_train.h lib/pkgconfig/dia_train.pc; do [ -f "$prefix/$f" ] || fail "not installed: $f"; done
  cmp -s "$prefix/include/dia_train.h" "$src/include/dia_train.h" || fail "installed dia_train.h differs from include/dia_train.h"
  [ -f "$libdir/libdia_train.so.$version" ] || fail "not installed: $libdir/libdia_train.so.$version"
  [ "$(readlink "$libdir/libdia_train.so")" = "libdia_train.so.$major" ] || fail "libdia_train.so is not a link to libdia_train.so.$major"
  [ "$(pkg-config --modversion dia_train)" = "$version" ] || fail "dia_train.pc version $(pkg-config --modversion dia_train) != $version"
  [ "$(pkg-config --variable=libdir dia_train)" = "$libdir" ] || fail "dia_train.pc libdir differs from dia.pc's"
  pkg-config --libs dia_train | grep -q -- '-ldia_train.*-ldia\b' ||
    fail "pkg-config --libs dia_train is '$(pkg-config --libs dia_train)', expected -ldia_train and (Requires: dia) -ldia"
  grep -q 'dia::dia_train' "$prefix/lib/cmake/dia/diaTargets.cmake" || fail "diaTargets.cmake has no dia::dia_train"
  if [ -x "$build/bin/make_toy_policy" ]; then
    "$build/bin/make_toy_policy" "$tmp/toy.dia" >/dev/null || fail "make_toy_policy"
    cp -r "$src/examples/train_c" "$tmp/train_c"
    make -s -C "$tmp/train_c" >"$tmp/tc.log" 2>&1 || { cat "$tmp/tc.log"; fail "examples/train_c: make (pkg-config dia_train)"; }
    "$tmp/train_c/train_point" "$tmp/train_c/point.yaml" "$tmp/toy.dia" "$tmp/toy_ft.dia" >"$tmp/tc.log" 2>&1 ||
      { cat "$tmp/tc.log"; fail "examples/train_c (Makefile): run"; }
    grep -q "^wrote $tmp/toy_ft.dia" "$tmp/tc.log" || { cat "$tmp/tc.log"; fail "examples/train_c (Makefile) wrote no policy"; }
    cmake -S "$src/examples/train_c" -B "$tmp/train_c_cmake" -DCMAKE_PREFIX_PATH="$prefix" \
      -DCMAKE_BUILD_TYPE=Release >"$tmp/tcc.log" 2>&1 || { cat "$tmp/tcc.log"; fail "examples/train_c: cmake configure (dia::dia_train)"; }
    cmake --build "$tmp/train_c_cmake" >>"$tmp/tcc.log" 2>&1 || { cat "$tmp/tcc.log"; fail "examples/train_c: cmake build"; }
    "$tmp/train_c_cmake/train_point" "$src/examples/train_c/point.yaml" "$tmp/toy.dia" "$tmp/toy_ft_cmake.dia" >"$tmp/tcc.log" 2>&1 ||
      { cat "$tmp/tcc.log"; fail "examples/train_c (CMake): run"; }
    cmp -s "$tmp/toy_ft.dia" "$tmp/toy_ft_cmake.dia" || fail "examples/train_c: the Makefile and CMake builds fine-tuned different policies"
    echo "test-install: examples/train_c built against the prefix (pkg-config dia_train, and dia::dia_train) and fine-tuned a toy policy"
  fi
elif [ -e "$prefix/lib/pkgconfig/dia_train.pc" ] || [ -e "$prefix/include/dia_train.h" ]; then
  fail "the training ABI installed by a tree without the trainer"
fi

# 5. The Python module, pip-installed offline, finding the prefix's libdia by itself; run
#    from the temporary directory so the source tree is not on sys.path.
cp -r "$src/bindings/python" "$tmp/pysrc"
rm -rf "$tmp/pysrc/build" "$tmp/pysrc"/*.egg-info
"$prefix/bin/python" -m pip install -q --no-build-isolation --no-index "$tmp/pysrc" >"$tmp/pip.log" 2>&1 ||
  { cat "$tmp/pip.log"; fail "pip install --no-build-isolation ./bindings/python"; }
(cd "$tmp" && "$prefix/bin/python" - "$ckpt" "$prefix" "$version" >"$tmp/out_py") <<'EOF' || fail "Python act"
import importlib.metadata, os, sys
import numpy as np
import dia

ckpt, prefix, version = sys.argv[1:]
where = os.path.realpath(dia.__file__)
if not where.startswith(os.path.realpath(prefix)):
    sys.exit(f"imported dia from {where}, not the venv")
lib = os.path.realpath(dia.library_path())
if not lib.startswith(os.path.realpath(prefix)):
    sys.exit(f"loaded {lib}, not the prefix's libdia")
if dia.version() != version or importlib.metadata.version("dia") != version:
    sys.exit(f"versions: library {dia.version()}, package {importlib.metadata.version('dia')}, expected {version}")
policy = dia.Policy.load(ckpt)
info = policy.info
print(f"libdia {dia.version()}, policy '{info.task_name}': obs {info.cond_steps} x {info.obs_dim}, "
      f"actions {info.horizon_steps} x {info.action_dim}, K {info.denoising_steps}")
k = np.arange(info.cond_steps * info.obs_dim) % 7
obs = np.float32(0.1) * k.astype(np.float32) - np.float32(0.3)
for deterministic in (True, False):
    chunk = dia.Session(policy, seed=1, deterministic=deterministic).act(obs)
    name = "deterministic" if deterministic else "exploring"
    print(name + ":" + "".join(" %.9g" % float(a) for a in chunk.reshape(-1)))
EOF

# 5b. The training path of the pip-installed module, as a user runs it: libdia_train found
#     next to the prefix's libdia (no DIA_TRAIN_LIBRARY), and two iterations of the
#     training example. A deadlock in that lookup hung here, hence the timeouts.
if [ -x "$prefix/bin/dia" ] && [ -f "$tmp/toy.dia" ]; then
  rc=0
  (cd "$tmp" && env -i PATH="$PATH" HOME="$tmp" timeout 30 "$prefix/bin/python" -c \
     "import dia; print(dia.train_library_path())" >"$tmp/train_lib") || rc=$?
  [ "$rc" != 124 ] || fail "dia.train_library_path() did not return within 30 s (a deadlock)"
  [ "$rc" = 0 ] || fail "dia.train_library_path() failed in the venv (exit $rc)"
  case "$(realpath "$(cat "$tmp/train_lib")")" in
    "$(realpath "$libdir")"/*) ;;
    *) fail "the venv's dia loaded $(cat "$tmp/train_lib"), not the prefix's libdia_train" ;;
  esac
  (cd "$tmp" && env -i PATH="$PATH" HOME="$tmp" timeout 120 "$prefix/bin/python" \
     "$src/examples/train_python/point_mass.py" "$tmp/toy.dia" --iterations 2 --n-envs 4) >"$tmp/tp.log" 2>&1 ||
    { cat "$tmp/tp.log"; fail "examples/train_python with the pip-installed module"; }
  grep -q "^itr 1: env steps" "$tmp/tp.log" || { cat "$tmp/tp.log"; fail "examples/train_python ran no second iteration"; }
  echo "test-install: dia.Trainer from the pip-installed module ($(cat "$tmp/train_lib")) ran examples/train_python"
fi

# 6. Same policy, seed and observation: the three languages agree bit for bit, and say
#    the same library version.
for f in out_c out_py; do
  cmp -s "$tmp/out_cpp" "$tmp/$f" || { diff "$tmp/out_cpp" "$tmp/$f" >&2; fail "$f differs from the C++ consumer"; }
done
head -1 "$tmp/out_cpp" | grep -q "^libdia $version," || fail "the consumers report $(head -1 "$tmp/out_cpp")"
[ "$(grep -c '^\(deterministic\|exploring\):' "$tmp/out_cpp")" = 2 ] || fail "consumers printed no actions"
cat "$tmp/out_cpp"
echo "test-install: cmake_consumer, c_pkgconfig and the pip-installed module agree (libdia $version)"
