#!/usr/bin/env bash
# The C++ layout of .clang-format (clang-format 14, Debian's), for every C++ file but the
# tutorial's programs (examples/: doc/tutorial.md quotes them line by line).
#   scripts/format.sh          reformat in place
#   scripts/format.sh --check  list the files that differ and exit 1 (CI: scripts/test.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
mapfile -t files < <(git ls-files '*.cpp' '*.h' '*.hpp' | grep -v '^examples/')
if [ "${1:-}" = "--check" ]; then
  bad=()
  for f in "${files[@]}"; do
    clang-format --dry-run --Werror "$f" > /dev/null 2>&1 || bad+=("$f")
  done
  if [ ${#bad[@]} -gt 0 ]; then
    echo "[format] ${#bad[@]} file(s) differ from .clang-format (run scripts/format.sh):"
    printf '  %s\n' "${bad[@]}"
    exit 1
  fi
  echo "[format] ${#files[@]} files match .clang-format"
else
  clang-format -i "${files[@]}"
  echo "[format] formatted ${#files[@]} files"
fi
