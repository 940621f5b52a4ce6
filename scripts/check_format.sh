#!/usr/bin/env bash
# Fails when a C, C++ or OpenCL C source differs from what clang-format 14
# makes of it with the project's .clang-format (GLSL is not checked:
# clang-format has no GLSL mode). Fix with: scripts/check_format.sh --fix
set -euo pipefail
cd "$(dirname "$0")/.."
FORMAT=$(command -v clang-format-14 || command -v clang-format || true)
if [ -z "$FORMAT" ]; then
  echo "check_format: clang-format 14 is not installed (Debian package clang-format-14)" >&2
  exit 1
fi
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files -- '*.c' '*.cpp' '*.h' '*.cl')
else  # a source tree without git (an unpacked archive)
  mapfile -t files < <(find bench fuzz host kernels tests -name '*.c' -o -name '*.cpp' -o -name '*.h' -o -name '*.cl' | sort)
fi
if [ "${1:-}" = "--fix" ]; then
  "$FORMAT" -i --style=file "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$FORMAT" --style=file --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  echo "check_format: ${#bad[@]} file(s) not formatted as .clang-format says:" >&2
  printf '  %s\n' "${bad[@]}" >&2
  echo "fix with: scripts/check_format.sh --fix" >&2
  exit 1
fi
echo "check_format: ${#files[@]} files formatted"
