#!/bin/sh
# Streaming at scale (bench/STREAMING.md): 10M and 100M generated triangles,
# streamed and in-core, with peak memory, CPU time and the load average.
# Usage: bench/stream_scale.sh [DIR] (about 4 GB free in DIR; files are removed at the end)
set -eu
Q="$(dirname "$0")/../build/quadcell"
DIR="${1:-/tmp}/quadcell-stream-bench"
mkdir -p "$DIR"
run() {  # label, then the command
  label=$1; shift
  echo "== $label   (load: $(cut -d' ' -f1-3 /proc/loadavg))"
  /usr/bin/time -v "$@" 2>&1 | grep -E 'ms:|->|Elapsed|User time|System time|Percent of CPU|Maximum resident'
}
for spec in 10000000:107 100000000:340; do
  n=${spec%%:*}; grid=${spec##*:}
  f="$DIR/g$n.ply"
  [ -f "$f" ] || "$Q" generate "$f" -n "$n"
  cat "$f" > /dev/null  # warm
  run "$n streamed, grid $grid" "$Q" simplify "$f" "$DIR/s.ply" --stream --grid "$grid" --stats "$DIR/s$n.json"
  run "$n in-core, grid $grid" "$Q" simplify "$f" "$DIR/i.ply" --in-core --grid "$grid"
  cmp "$DIR/s.ply" "$DIR/i.ply" && echo "identical output"
  if [ "$n" = 100000000 ] && (sync && echo 3 > /proc/sys/vm/drop_caches) 2>/dev/null; then
    run "$n streamed, cold cache" "$Q" simplify "$f" "$DIR/s.ply" --stream --grid "$grid"
  fi
done
rm -rf "$DIR"
