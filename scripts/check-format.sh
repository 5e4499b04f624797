#!/usr/bin/env bash
# The tree formatted with its own .clang-format (Debian's clang-format 14): exits 1 and lists
# the first unformatted lines when any tracked C++ file differs from clang-format's output.
#
#   scripts/check-format.sh            check every tracked .cc / .h
#   scripts/check-format.sh FILE...    check these files
#   scripts/check-format.sh --fix      format every tracked .cc / .h in place
#   scripts/check-format.sh --self-test
#                                      first prove that the check fails on an unformatted line
#                                      and passes on a formatted one, then check the tree (ctest)
set -euo pipefail
cd "$(dirname "$0")/.."
CF=$(command -v clang-format-14 || command -v clang-format || true)
[ -n "$CF" ] || { echo "check-format: clang-format is not installed (scripts/install-deps.sh)" >&2; exit 2; }

tracked() { git ls-files '*.cc' '*.h'; }

check() {  # FILE...: 0 when all are formatted
  local bad=0 f
  for f in "$@"; do
    if ! out=$("$CF" --style=file --dry-run --Werror "$f" 2>&1); then
      bad=$((bad + 1))
      [ "$bad" -le 5 ] && printf '%s\n' "$out" | grep -m 3 "error:" >&2
    fi
  done
  if [ "$bad" -gt 0 ]; then
    echo "check-format: $bad of $# files are not formatted; run scripts/check-format.sh --fix" >&2
    return 1
  fi
  echo "check-format: $# files formatted"
}

case "${1:-}" in
  --fix)
    tracked | xargs "$CF" --style=file -i
    echo "check-format: formatted $(tracked | wc -l) files"
    ;;
  --self-test)
    tmp=$(mktemp -d)
    trap 'rm -rf "$tmp"' EXIT
    cp .clang-format "$tmp/"
    printf 'int   f( int x ){return x;}\n' > "$tmp/bad.cc"
    printf 'int f(int x) { return x; }\n' > "$tmp/good.cc"
    if check "$tmp/bad.cc" 2> /dev/null; then
      echo "check-format: self-test: an unformatted line passed the check" >&2
      exit 1
    fi
    check "$tmp/good.cc" > /dev/null || { echo "check-format: self-test: a formatted line failed" >&2; exit 1; }
    # shellcheck disable=SC2046
    check $(tracked)
    ;;
  "")
    # shellcheck disable=SC2046
    check $(tracked)
    ;;
  *) check "$@" ;;
esac
