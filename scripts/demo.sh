#!/usr/bin/env bash
# ./run demo: simplify one bundled mesh at three sizes and print a table.
# usage: demo.sh QUADCELL_BINARY INPUT_MESH OUT_DIR
set -euo pipefail
tool=$1 in=$2 out=$3
mkdir -p "$out"
name=$(basename "$in"); name=${name%%.*}

# A value from the stats JSON (written with one key per line).
field() { grep -m1 "\"$2\"" "$1" | sed -E 's/.*: *"?([^",]*)"?,?$/\1/'; }

input_tris=$("$tool" info --json "$in" | grep -m1 '"triangles"' | sed -E 's/[^0-9]//g')
printf '%s: %s triangles\n\n' "$in" "$input_tris"
printf '%-8s %10s %10s %12s %14s %10s %10s %10s  %s\n' size triangles vertices grid "max cell err" "mean err" hausdorff "time ms" file
for pct in 10 3 1; do
  target=$(( input_tris * pct / 100 ))
  file="$out/$name-$pct%.ply"
  stats="$out/$name-$pct%.json"
  start=$(date +%s.%N)
  "$tool" simplify "$in" "$file" --target-triangles "$target" --stats "$stats" -q
  end=$(date +%s.%N)
  tris=$(sed -n '/"output"/,/}/p' "$stats" | grep '"triangles"' | sed -E 's/[^0-9]//g')
  verts=$(sed -n '/"output"/,/}/p' "$stats" | grep '"vertices"' | sed -E 's/[^0-9]//g')
  grid=$(tr -d ' \n' < "$stats" | grep -o '"grid":\[[0-9,]*\]' | sed -E 's/"grid":\[([0-9]+),([0-9]+),([0-9]+)\]/\1x\2x\3/')
  err=$(field "$stats" max_cell_error_relative)
  ms=$(awk -v a="$start" -v b="$end" 'BEGIN { printf "%.1f", (b - a) * 1000 }')
  errpct=$(awk -v e="$err" 'BEGIN { printf "%.3f%%", e * 100 }')
  # The measured error (Embree, Metro-style, both directions) and the
  # side-by-side picture, in one pass, outside the timed command.
  measure="$out/$name-$pct%-error.json"
  "$tool" compare "$in" "$file" -o "$out/$name-$pct%-compare.png" --json "$measure" -q
  mean=$(awk -v e="$(field "$measure" mean_relative)" 'BEGIN { printf "%.3f%%", e * 100 }')
  haus=$(awk -v e="$(field "$measure" hausdorff_relative)" 'BEGIN { printf "%.3f%%", e * 100 }')
  printf '%-8s %10s %10s %12s %14s %10s %10s %10s  %s\n' "$pct%" "$tris" "$verts" "$grid" "$errpct" "$mean" "$haus" "$ms" "$file"
done
echo
echo "max cell err: largest RMS plane distance in a cell, % of the bbox diagonal; time: the whole command (read, simplify, write)."
echo "mean err, hausdorff: measured distance between input and output surfaces, both directions, % of the input's bbox diagonal"
echo "  (quadcell measure: Embree closest points; pictures: $out/$name-<size>-compare.png)."
echo "outputs and per-run stats (JSON) are in $out/"
