#!/usr/bin/env bash
# dia.Trainer from a checkout as a user runs it: only PYTHONPATH=bindings/python set, no
# DIA_LIBRARY or DIA_TRAIN_LIBRARY, so the module finds libdia and libdia_train in the
# source tree's build directory by itself (bindings/python/dia/__init__.py, docs/USING.md
# "Use it in your project"). The other Python tests set both variables and so never ran this
# lookup, which deadlocked (the library lock taken twice). scripts/test-install.sh does the
# same for the pip-installed module.
# Usage: python_from_source.sh PYTHON SOURCE_DIR BUILD_DIR MAKE_TOY_POLICY
set -euo pipefail
python=$1 src=$(cd "$2" && pwd) build=$(cd "$3" && pwd) make_toy=$4
fail() { echo "python_from_source: FAIL: $*" >&2; exit 1; }
case "$build" in
  "$src"/build*) ;;
  *) echo "python_from_source: $build is not a build* directory of $src; the module would not look there (skipped)"
     exit 77 ;;
esac
tmp=$(mktemp -d "${TMPDIR:-/tmp}/dia-py-src.XXXXXX")
trap 'rm -rf "$tmp"' EXIT
"$make_toy" "$tmp/base.dia" > /dev/null || fail "make_toy_policy"
# A user's environment: none of the variables that name the libraries.
as_user() { (cd "$tmp" && env -u DIA_LIBRARY -u DIA_TRAIN_LIBRARY -u LD_LIBRARY_PATH PYTHONPATH="$src/bindings/python" \
               PYTHONDONTWRITEBYTECODE=1 timeout "$@"); }
rc=0
as_user 30 "$python" -c "import dia; print(dia.library_path()); print(dia.train_library_path())" > "$tmp/paths" || rc=$?
[ "$rc" != 124 ] || fail "dia.train_library_path() did not return within 30 s (a deadlock)"
[ "$rc" = 0 ] || fail "dia.train_library_path() failed (exit $rc)"
lib=$(sed -n 1p "$tmp/paths") train=$(sed -n 2p "$tmp/paths")
case "$(realpath "$lib")" in "$src"/build*/lib/*) ;; *) fail "loaded libdia from $lib, not a build tree of $src" ;; esac
[ "$(dirname "$(realpath "$train")")" = "$(dirname "$(realpath "$lib")")" ] ||
  fail "libdia_train ($train) is not next to libdia ($lib)"
# The training example, two iterations (the learning itself is train_abi.ExamplePython's).
as_user 120 "$python" "$src/examples/train_python/point_mass.py" "$tmp/base.dia" --iterations 2 --n-envs 4 \
  > "$tmp/log" 2>&1 || { cat "$tmp/log"; fail "examples/train_python/point_mass.py"; }
grep -q "^itr 1: env steps" "$tmp/log" || { cat "$tmp/log"; fail "no second iteration"; }
echo "python_from_source: dia.Trainer ran from the source tree ($train)"
