#!/usr/bin/env bash
# clang-tidy with a conservative check set (bugprone-*, performance-*) on every public header,
# through one translation unit that instantiates the templates. Fails on any finding.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
checks='-*,bugprone-*,performance-*,-bugprone-easily-swappable-parameters,-bugprone-exception-escape'
out="$(clang-tidy "$root/tests/tidy/instantiate.cpp" -checks="$checks" -warnings-as-errors='*' \
  -header-filter="$root/(include/dpems|examples/phev_study)/.*" -quiet -- -std=c++20 -I"$root/include" -I"$root/examples" \
  -isystem /usr/include/eigen3 -DDPEMS_DATA_DIR="\"$root/data\"" 2>&1)" || { echo "$out"; exit 1; }
echo "clang-tidy: no findings in include/dpems (checks: $checks)"
