#!/usr/bin/env bash
# Mutation check: do the CPU-only tests notice plausible bugs?
#
# Copies the working tree (tracked and untracked, non-ignored files) to a
# scratch directory, builds it CPU-only (no OpenCL, no Vulkan, no benchmarks),
# checks the CPU tests pass there unmutated, then for each mutation in the
# table below: applies it (one exact textual replacement), rebuilds
# incrementally, runs the CPU tests with a time limit, records CAUGHT (naming
# the first failing test) or MISSED, and restores the file.
#
#   scripts/mutate.sh [--keep] [--list] [--diff] [--exclude REGEX] [ID...]
#     ID...    run only these mutations (default: all)
#     --keep   keep the scratch directory (printed at the end)
#     --list   print the mutation table and exit (no build)
#     --diff   print each mutation as a diff against the working tree and exit
#     --exclude REGEX   leave out the tests whose names match (ctest -E), e.g. a
#              test still being written that fails unmutated; the default runs all
#   Environment:
#     QC_BUILD_LOCK=FILE     take `flock FILE` around every build and test step
#                            (machines where builds are shared); unset: no lock
#     QC_MUTATE_LIMIT=SECS   time limit for one mutation's tests (default: three
#                            times the unmutated run, at least 120 s)
#     QUADCELL_SHARED_DATA   the shared mesh set (default: ../shared/data beside
#                            this checkout, when present, as the normal build sees it)
#     JOBS                   build and test parallelism (default: nproc)
#
# Exit status: 0 every mutation caught; 1 some mutation missed; 2 the check
# itself is broken (a pattern not found exactly once, the unmutated build or
# tests failing, a mutation that does not compile).
set -euo pipefail
# The whole script is one { ... } block, so bash reads all of it before running
# any: editing this file during a run cannot change the run.
{
export LC_ALL=C  # byte-wise string lengths and matching in the replacements
# A quoted replacement is literal anyway, but `&` must never mean "the match".
shopt -u patsub_replacement 2>/dev/null || true

ROOT=$(cd "$(dirname "$0")/.." && pwd)
JOBS=${JOBS:-$(nproc 2>/dev/null || echo 2)}

# ---------------------------------------------------------------- mutations
# One row per mutation: id, file, description, exact old text, new text.
# The old text must occur exactly once in the file ($'...' for several lines),
# so that a mutation can never silently become a no-op as the code evolves.
M_ID=() M_FILE=() M_DESC=() M_OLD=() M_NEW=()
mutation() { M_ID+=("$1") M_FILE+=("$2") M_DESC+=("$3") M_OLD+=("$4") M_NEW+=("$5"); }

# --- the solve (host/core/quadric_math.h, host/backends/cpu/solve_representatives.cpp)
mutation quadric-lower-clamp host/core/quadric_math.h \
  "solve: lower-face clamp distance sign flipped (mean-lo)" \
  '(cell_lo[k] - mean[k]) / y[k]' \
  '(mean[k] - cell_lo[k]) / y[k]'
mutation quadric-eigen-cutoff host/core/quadric_math.h \
  "solve: singular-value cutoff absolute, not relative to lmax" \
  'if (l[i] < QC_EIGEN_CUTOFF * lmax) continue;' \
  'if (l[i] < QC_EIGEN_CUTOFF) continue;'
mutation mean-merge-count host/backends/cpu/solve_representatives.cpp \
  "cell mean: merged worker counts as 1 vertex (wrong divisor)" \
  'sums[c].count += add.count;' \
  'sums[c].count += 1;'
mutation vertex-max-error host/backends/cpu/solve_representatives.cpp \
  "kVertex: keeps the vertex of largest error, not least" \
  'if (e < best[c] || best_vertex[c] == QC_NO_CELL) {' \
  'if (e > best[c] || best_vertex[c] == QC_NO_CELL) {'

# --- the quadrics (host/core/quadric_math.h, host/backends/cpu/accumulate_quadrics.cpp)
mutation quadric-plane-offset host/core/quadric_math.h \
  "plane offset d uses u0.y for the z term (typo)" \
  'const float d = -((nx * u0x + ny * u0y) + nz * u0z);' \
  'const float d = -((nx * u0x + ny * u0y) + nz * u0y);'
mutation quadric-one-cell-weight host/backends/cpu/accumulate_quadrics.cpp \
  "accumulate: a one-cell triangle adds once, not 3x" \
  'for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += 3 * fx[i];' \
  'for (int i = 0; i < QC_QUADRIC_TERMS; ++i) dst[i] += fx[i];'

# --- the grid and binning (host/core/grid.cpp, grid.h, host/backends/cpu/bin_vertices.cpp)
mutation grid-dims-floor host/core/grid.cpp \
  "grid: cells per axis floored, not ceiled (short axes lose a cell)" \
  'const double cells = std::ceil(e / extent * double(g.resolution));' \
  'const double cells = std::floor(e / extent * double(g.resolution));'
mutation grid-top-clamp host/core/grid.h \
  "cell coordinate clamp off by one (top face gets cell dims)" \
  'return i < g.dims[axis] ? i : g.dims[axis] - 1;' \
  'return i <= g.dims[axis] ? i : g.dims[axis] - 1;'
mutation bin-rehash-load host/backends/cpu/bin_vertices.cpp \
  "key hash grows only when full (load factor 1: probe never ends)" \
  'if (keys_.size() * 2 > slots_.size()) rehash(slots_.size() * 2);' \
  'if (keys_.size() > slots_.size()) rehash(slots_.size() * 2);'

# --- remap and dedupe (host/backends/cpu/remap_filter_triangles.cpp, dedupe_compact.cpp)
mutation remap-degenerate host/backends/cpu/remap_filter_triangles.cpp \
  "degenerate test misses c0==c2 (keeps two-cell triangles)" \
  'if (c0 == c1 || c1 == c2 || c0 == c2) {' \
  'if (c0 == c1 || c1 == c2) {'
mutation dedupe-home-slot host/backends/cpu/dedupe_compact.cpp \
  "dedupe lookup checks the home slot only (collisions missed)" \
  $'    for (size_t i = tri_hash(t) & mask_;; i = (i + 1) & mask_) {\n      if (slots_[i] == kEmpty) return false;\n      if (tris_[slots_[i]] == t) return true;\n    }' \
  $'    const size_t i = tri_hash(t) & mask_;\n    return slots_[i] != kEmpty && tris_[slots_[i]] == t;'
mutation dedupe-opposite-winding host/backends/cpu/dedupe_compact.cpp \
  "opposite test looks up the same winding, not the reverse" \
  'set.contains(Tri{tri.a, tri.c, tri.b})' \
  'set.contains(Tri{tri.a, tri.b, tri.c})'

# --- readers (host/io/*_reader.cpp)
mutation ply-face-min-bytes host/io/ply_reader.cpp \
  "PLY binary face minimum size leaves out the index bytes" \
  '? type_size(prop.count_type) + (index_list ? 3 * type_size(prop.type) : 0)' \
  '? type_size(prop.count_type)'
mutation ply-index-bound host/io/ply_reader.cpp \
  "PLY binary face index check > instead of >= vertex count" \
  'if (v[c] >= vertex_count) {' \
  'if (v[c] > vertex_count) {'
mutation ply-be-swap32 host/io/ply_reader.cpp \
  "PLY big-endian: 32-bit values (float, int) not byte-swapped" \
  $'      if constexpr (kSwap) v = __builtin_bswap32(v);\n      if (t == PlyType::kInt32) return double(int32_t(v));' \
  $'      if (t == PlyType::kInt32) return double(int32_t(v));'
mutation obj-relative-index host/io/obj_parser.cpp \
  "OBJ negative index: -1 maps one past the last vertex" \
  '*out = uint32_t(int64_t(have) + v);' \
  '*out = uint32_t(int64_t(have) + v + 1);'
mutation off-index-bound host/io/off_reader.cpp \
  "OFF face index check > instead of >= vertex count" \
  'if (uint64_t(v) >= nv)' \
  'if (uint64_t(v) > nv)'
mutation stl-size-overflow host/io/stl_parser.cpp \
  "STL binary size check in 32 bits (84+50n wraps)" \
  'binary = size == 84 + 50 * uint64_t(n);' \
  'binary = size == 84 + 50 * n;'
mutation gltf-accessor-end host/io/gltf_reader.cpp \
  "glTF accessor bounds leave out the last element's size" \
  'U(stride) * (a.count - 1) + elem > bv.byteLength' \
  'U(stride) * (a.count - 1) > bv.byteLength'

# --- streaming (host/stream/triangle_stream.cpp)
# (Not PlyStream::next_chunk's count: read_faces_range clamps it again, so
# the same slip there changes nothing.)
mutation stream-spool-last-chunk host/stream/triangle_stream.cpp \
  "spool read: chunk ignores the triangles left (last chunk)" \
  'const size_t n = size_t(std::min<uint64_t>(left, max_triangles));' \
  'const size_t n = max_triangles;'

# Labels run first to last, fastest first, so a caught mutation ends early;
# labels not named here run after these. Never run: the device backends and
# the long tests.
LABEL_ORDER=(unit io cpu stream error)
EXCLUDE_LABELS='opencl|vulkan|slow'

# ---------------------------------------------------------------- helpers
die() { echo "mutate: error: $*" >&2; exit 2; }
note() { echo "== $*"; }

lock() { if [ -n "${QC_BUILD_LOCK:-}" ]; then exec 9>>"$QC_BUILD_LOCK"; flock 9; fi; }
unlock() { if [ -n "${QC_BUILD_LOCK:-}" ]; then flock -u 9; exec 9>&-; fi; }

# read_file FILE -> $TEXT, byte for byte (a command substitution would drop
# trailing newlines).
read_file() { TEXT=; IFS= read -r -d '' TEXT <"$1" || true; }

# occurrences TEXT NEEDLE: how many times NEEDLE occurs (non-overlapping).
occurrences() {
  local rest=${1//"$2"/}
  echo $(( (${#1} - ${#rest}) / ${#2} ))
}

# line_of TEXT NEEDLE: the line its first occurrence starts on.
line_of() {
  local before=${1%%"$2"*} nl
  nl=${before//[!$'\n']/}
  echo $(( ${#nl} + 1 ))
}

# check_mutation I DIR: the old text occurs exactly once in DIR's copy of the
# file; sets LINE. Loud failure otherwise.
check_mutation() {
  local i=$1 dir=$2 f n
  f="$dir/${M_FILE[$i]}"
  [ -f "$f" ] || { echo "mutate: ${M_ID[$i]}: no file ${M_FILE[$i]}" >&2; return 1; }
  [ "${M_OLD[$i]}" != "${M_NEW[$i]}" ] || { echo "mutate: ${M_ID[$i]}: new text equals old text" >&2; return 1; }
  read_file "$f"
  n=$(occurrences "$TEXT" "${M_OLD[$i]}")
  if [ "$n" -ne 1 ]; then
    echo "mutate: ${M_ID[$i]}: the old text occurs $n times in ${M_FILE[$i]} (must be exactly once):" >&2
    printf '%s\n' "${M_OLD[$i]}" | sed 's/^/    | /' >&2
    return 1
  fi
  LINE=$(line_of "$TEXT" "${M_OLD[$i]}")
}

# apply_mutation I: replace the old text by the new in the scratch copy.
apply_mutation() {
  local i=$1 f="$SRC/${M_FILE[$i]}"
  check_mutation "$i" "$SRC" || die "${M_ID[$i]}: cannot apply"
  printf '%s' "${TEXT/"${M_OLD[$i]}"/"${M_NEW[$i]}"}" >"$f"
  read_file "$f"
  [ "$(occurrences "$TEXT" "${M_OLD[$i]}")" -eq 0 ] || [[ "${M_NEW[$i]}" == *"${M_OLD[$i]}"* ]] ||
    die "${M_ID[$i]}: replacement did not take"
}

# build LOG: incremental build of the scratch tree.
build() { cmake --build "$BUILD" -j"$JOBS" >"$1" 2>&1; }

# The labels to run, in order: LABEL_ORDER first, then any other CPU label.
test_labels() {
  local all l
  all=$(ctest --test-dir "$BUILD" --print-labels | sed -n 's/^  //p')
  LABELS=()
  for l in "${LABEL_ORDER[@]}"; do grep -qx "$l" <<<"$all" && LABELS+=("$l"); done
  for l in $all; do
    [[ "$l" =~ ^($EXCLUDE_LABELS)$ ]] && continue
    [[ " ${LABELS[*]} " == *" $l "* ]] || LABELS+=("$l")
  done
  [ ${#LABELS[@]} -gt 0 ] || die "no test labels found in $BUILD"
}

# run_tests LOG LIMIT: the CPU tests label by label, stopping at the first
# failure. Sets FIRST_FAIL ("" when all pass). LIMIT (seconds, 0: none) bounds
# the whole run; a test also fails alone when it runs past LIMIT (a hang).
# LIMIT 0 (the unmutated run) also runs on past failures, and ALL_FAILS lists
# every failing test, so one look shows everything to fix (or --exclude).
run_tests() {
  local log=$1 limit=$2 deadline left l rc failed=$BUILD/Testing/Temporary/LastTestsFailed.log
  FIRST_FAIL= ALL_FAILS=
  : >"$log"
  deadline=$(( $(date +%s) + limit ))
  for l in "${LABELS[@]}"; do
    rm -f "$failed"
    local cmd=(ctest --test-dir "$BUILD" -L "^$l\$" -LE "$EXCLUDE_LABELS" -j"$JOBS"
               --output-on-failure --no-tests=ignore)
    [ "$limit" -eq 0 ] || cmd+=(--stop-on-failure)
    [ -z "$EXCLUDE_TESTS" ] || cmd+=(-E "$EXCLUDE_TESTS")
    if [ "$limit" -gt 0 ]; then
      left=$(( deadline - $(date +%s) ))
      if [ "$left" -le 0 ]; then FIRST_FAIL="(time limit before label $l)"; return; fi
      # ctest stops a hung test itself (and names it); `timeout`, a little
      # later, is the backstop for ctest.
      cmd=(timeout -k 10 "$(( left + 30 ))" "${cmd[@]}" --timeout "$left")
    fi
    echo "---- label $l: ${cmd[*]}" >>"$log"
    rc=0
    "${cmd[@]}" >>"$log" 2>&1 || rc=$?
    if [ "$rc" -ne 0 ]; then
      local first
      if [ -s "$failed" ]; then
        first=$(head -n1 "$failed" | cut -d: -f2-)
        # (no grep -q: an early exit would break the pipe under pipefail)
        if grep -F " $first " "$log" | grep '\*\*\*Timeout' >/dev/null; then first+=" (timeout)"; fi
      elif [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then first="(time limit in label $l)"
      else first="(ctest exit $rc in label $l)"
      fi
      FIRST_FAIL=${FIRST_FAIL:-$first}
      [ "$limit" -gt 0 ] && return
      ALL_FAILS+="$( [ -s "$failed" ] && cut -d: -f2- "$failed" || echo "$first")"$'\n'
    fi
  done
}

# ---------------------------------------------------------------- arguments
KEEP=0 LIST=0 DIFF=0 EXCLUDE_TESTS= WANT=()
while [ $# -gt 0 ]; do
  a=$1
  shift
  case "$a" in
    --exclude) [ $# -gt 0 ] || die "--exclude needs a regex"; EXCLUDE_TESTS=$1; shift ;;
    --exclude=*) EXCLUDE_TESTS=${a#--exclude=} ;;
    --keep) KEEP=1 ;;
    --list) LIST=1 ;;
    --diff) DIFF=1 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option $a (see --help)" ;;
    *) WANT+=("$a") ;;
  esac
done

SELECTED=()
if [ ${#WANT[@]} -eq 0 ]; then
  SELECTED=("${!M_ID[@]}")
else
  for w in "${WANT[@]}"; do
    found=
    for i in "${!M_ID[@]}"; do [ "${M_ID[$i]}" = "$w" ] && found=$i; done
    [ -n "$found" ] || die "no mutation '$w' (ids: ${M_ID[*]})"
    SELECTED+=("$found")
  done
fi
# Ids are unique: a command line names one row.
dups=$(printf '%s\n' "${M_ID[@]}" | sort | uniq -d)
[ -z "$dups" ] || die "duplicate mutation ids: $dups"

# Every selected pattern is checked against the working tree before anything
# is built: a stale pattern fails at once, loudly.
bad=0
declare -A LINE_OF=()
for i in "${SELECTED[@]}"; do
  if check_mutation "$i" "$ROOT"; then LINE_OF[$i]=$LINE; else bad=1; fi
done
[ "$bad" -eq 0 ] || die "mutation table out of date with the code (see above)"

if [ "$LIST" -eq 1 ]; then
  for i in "${SELECTED[@]}"; do
    printf '%-24s %-42s %s\n' "${M_ID[$i]}" "${M_FILE[$i]}:${LINE_OF[$i]}" "${M_DESC[$i]}"
  done
  exit 0
fi

if [ "$DIFF" -eq 1 ]; then
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/qc-mutate-diff.XXXXXX")
  trap 'rm -rf "$tmp"' EXIT
  for i in "${SELECTED[@]}"; do
    SRC=$tmp/${M_ID[$i]}
    mkdir -p "$SRC/$(dirname "${M_FILE[$i]}")"
    cp "$ROOT/${M_FILE[$i]}" "$SRC/${M_FILE[$i]}"
    apply_mutation "$i"
    echo "# ${M_ID[$i]}: ${M_DESC[$i]}"
    (cd "$tmp" && diff -u --label "a/${M_FILE[$i]}" --label "b/${M_FILE[$i]}" \
      "$ROOT/${M_FILE[$i]}" "${M_ID[$i]}/${M_FILE[$i]}") || true
  done
  exit 0
fi

# ---------------------------------------------------------------- scratch copy
START=$(date +%s)
SCRATCH=$(mktemp -d "${TMPDIR:-/tmp}/qc-mutate.XXXXXX")
SRC=$SCRATCH/src BUILD=$SCRATCH/build LOGS=$SCRATCH/logs
cleanup() {
  unlock 2>/dev/null || true
  if [ "$KEEP" -eq 1 ]; then echo "== scratch kept: $SCRATCH"; else rm -rf "$SCRATCH"; fi
}
trap cleanup EXIT
mkdir -p "$SRC" "$LOGS"

# Tracked and untracked non-ignored files as they are now (uncommitted edits
# included); files deleted in the working tree are skipped.
note "copying the working tree to $SRC"
git -C "$ROOT" ls-files -co --exclude-standard -z |
  while IFS= read -r -d '' f; do [ -e "$ROOT/$f" ] || [ -L "$ROOT/$f" ] && printf '%s\0' "$f"; done |
  tar -C "$ROOT" --null -T - -cf - | tar -C "$SRC" -xf -

# The tests look for the shared mesh set beside the checkout; the scratch copy
# has none there, so point them at the real one.
if [ -z "${QUADCELL_SHARED_DATA:-}" ] && [ -d "$ROOT/../shared/data" ]; then
  export QUADCELL_SHARED_DATA=$(cd "$ROOT/../shared/data" && pwd)
fi

# The glTF validator tests use the npm package ./run installs under build/node
# (tests/gltf_lod.cmake looks in the build tree): lend the scratch build that one.
mkdir -p "$BUILD"
[ -d "$ROOT/build/node/node_modules" ] && ln -s "$ROOT/build/node" "$BUILD/node"

# ---------------------------------------------------------------- baseline
# CPU only: the device backends switch themselves off when find_package fails.
note "configuring a CPU-only Release build in $BUILD"
cmake -S "$SRC" -B "$BUILD" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_DISABLE_FIND_PACKAGE_OpenCL=ON -DCMAKE_DISABLE_FIND_PACKAGE_Vulkan=ON \
  -DQUADCELL_BUILD_BENCH=OFF >"$LOGS/configure.log" 2>&1 ||
  { cat "$LOGS/configure.log" >&2; die "configure failed"; }
if grep -q "backend on" "$LOGS/configure.log"; then
  grep "backend on" "$LOGS/configure.log" >&2
  die "a device backend is still on in the scratch build"
fi

note "building unmutated (-j$JOBS)"
lock
t0=$(date +%s)
build "$LOGS/baseline-build.log" || { unlock; tail -n 40 "$LOGS/baseline-build.log" >&2; die "unmutated build failed"; }
t1=$(date +%s)
test_labels
note "testing unmutated (labels: ${LABELS[*]}${EXCLUDE_TESTS:+; leaving out tests matching $EXCLUDE_TESTS})"
run_tests "$LOGS/baseline-test.log" 0
t2=$(date +%s)
unlock
if [ -n "$FIRST_FAIL" ]; then
  tail -n 40 "$LOGS/baseline-test.log" >&2
  echo "mutate: failing unmutated:" >&2
  printf '%s' "$ALL_FAILS" | sed 's/^/    /' >&2
  die "unmutated tests fail: fix those first (or leave them out: --exclude REGEX)"
fi
BASE_TEST=$(( t2 - t1 ))
LIMIT=${QC_MUTATE_LIMIT:-$(( BASE_TEST * 3 > 120 ? BASE_TEST * 3 : 120 ))}
note "unmutated: build $(( t1 - t0 )) s, tests $BASE_TEST s; limit per mutation $LIMIT s"

# ---------------------------------------------------------------- mutations
RESULT=() FAILED_TEST=() SECS=()
status=0
n=0
for i in "${SELECTED[@]}"; do
  n=$(( n + 1 ))
  id=${M_ID[$i]} f=$SRC/${M_FILE[$i]}
  note "[$n/${#SELECTED[@]}] $id (${M_FILE[$i]}:${LINE_OF[$i]}): ${M_DESC[$i]}"
  cp -p "$f" "$SCRATCH/original"
  s0=$(date +%s)
  apply_mutation "$i"
  lock
  if ! build "$LOGS/$id-build.log"; then
    RESULT[$i]=NO-BUILD FAILED_TEST[$i]="(see $id-build.log)" status=2
    grep -m3 "error" "$LOGS/$id-build.log" >&2 || true
  else
    run_tests "$LOGS/$id-test.log" "$LIMIT"
    if [ -n "$FIRST_FAIL" ]; then RESULT[$i]=CAUGHT FAILED_TEST[$i]=$FIRST_FAIL
    else RESULT[$i]=MISSED FAILED_TEST[$i]=- status=$(( status > 1 ? status : 1 ))
    fi
  fi
  unlock
  # Restored with a fresh mtime (cp without -p), so the next build
  # recompiles what the mutation touched.
  cp "$SCRATCH/original" "$f"
  cmp -s "$SCRATCH/original" "$f" || die "$id: could not restore ${M_FILE[$i]}"
  SECS[$i]=$(( $(date +%s) - s0 ))
  echo "   ${RESULT[$i]} ${FAILED_TEST[$i]} (${SECS[$i]} s)"
done

# ---------------------------------------------------------------- report
echo
printf '%-24s %-42s %-62s %-8s %s\n' ID FILE:LINE DESCRIPTION RESULT "FIRST FAILING TEST (time)"
for i in "${SELECTED[@]}"; do
  printf '%-24s %-42s %-62s %-8s %s\n' "${M_ID[$i]}" "${M_FILE[$i]}:${LINE_OF[$i]}" "${M_DESC[$i]}" \
    "${RESULT[$i]}" "${FAILED_TEST[$i]} (${SECS[$i]} s)"
done
caught=0 missed=0
for i in "${SELECTED[@]}"; do
  case "${RESULT[$i]}" in CAUGHT) caught=$(( caught + 1 )) ;; MISSED) missed=$(( missed + 1 )) ;; esac
done
echo
note "$caught caught, $missed missed of ${#SELECTED[@]}; total $(( $(date +%s) - START )) s${EXCLUDE_TESTS:+ (tests matching $EXCLUDE_TESTS left out)}"
[ "$KEEP" -eq 1 ] && echo "== logs: $LOGS"
exit "$status"
}
