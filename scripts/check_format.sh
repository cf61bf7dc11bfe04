#!/usr/bin/env bash
# The format check: every C++ and CUDA source git tracks must be as clang-format 14 formats it with
# the repository's .clang-format. Lists each file it would change and exits 1; exit 0 when none.
#   scripts/check_format.sh          # check
#   scripts/check_format.sh --fix    # format the files in place
set -euo pipefail
cd "$(dirname "$0")/.."
cf=${CLANG_FORMAT:-$(command -v clang-format-14 || command -v clang-format || true)}
if [ -z "$cf" ]; then
  echo "check_format: error: clang-format not found (Debian: apt-get install clang-format)" >&2
  exit 2
fi
version=$("$cf" --version)
case $version in
  *"version 14."*) ;;
  *) echo "check_format: error: $cf is not clang-format 14 ($version); other versions format differently" >&2
     exit 2 ;;
esac
mapfile -t files < <(git ls-files '*.cpp' '*.hpp' '*.cu' '*.cuh' '*.h')
if [ "${1:-}" = "--fix" ]; then
  "$cf" -i "${files[@]}"
  exit 0
fi
bad=()
for f in "${files[@]}"; do
  "$cf" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
  printf 'check_format: not formatted: %s\n' "${bad[@]}" >&2
  echo "check_format: ${#bad[@]} of ${#files[@]} files differ from clang-format 14's output; run scripts/check_format.sh --fix" >&2
  exit 1
fi
echo "check_format: ${#files[@]} C++ and CUDA sources formatted"
