#!/usr/bin/env bash
# `dia convert` (the trainer's) and `dia_convert` (the runtime's) are one conversion: the same
# bytes for bf16 out, an exact round trip through fp32, and a bad argument or input fails
# without writing anything.
# Usage: convert_cli.sh DIA DIA_CONVERT MAKE_RANDOM_CHECKPOINT
set -euo pipefail
dia=$1; dia_convert=$2; make_ckpt=$3
d=$(mktemp -d)
trap 'rm -rf "$d"' EXIT
"$make_ckpt" "$d/in.dia" --preset tiny --seed 5 > /dev/null
"$dia" convert --weights bf16 "$d/in.dia" "$d/a.dia" > /dev/null
"$dia_convert" --weights bf16 "$d/in.dia" "$d/b.dia" > /dev/null
cmp "$d/a.dia" "$d/b.dia"
if cmp -s "$d/in.dia" "$d/a.dia"; then echo "bf16 conversion changed nothing"; exit 1; fi
"$dia" convert --weights fp32 "$d/a.dia" "$d/f.dia" > /dev/null
"$dia" convert --weights bf16 "$d/f.dia" "$d/a2.dia" > /dev/null
cmp "$d/a.dia" "$d/a2.dia"
if "$dia" convert --weights fp16 "$d/in.dia" "$d/x.dia" 2> /dev/null; then echo "fp16 accepted"; exit 1; fi
echo junk > "$d/j.dia"
if "$dia" convert --weights bf16 "$d/j.dia" "$d/x.dia" 2> "$d/err"; then echo "junk accepted"; exit 1; fi
grep -q "j.dia" "$d/err" || { cat "$d/err"; echo "the error does not name the file"; exit 1; }
[ ! -e "$d/x.dia" ]
echo "dia convert: same bytes as dia_convert, exact fp32 round trip, bad input refused"
