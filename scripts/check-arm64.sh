#!/usr/bin/env bash
# Another CPU: cross-builds the test suite for 64-bit ARM (AArch64: Graviton, Ampere, Raspberry
# Pi 4/5, Apple Silicon under Linux) with Debian's g++ 12 cross compiler and runs it under
# qemu-user, as a stage of scripts/run-tests.sh. There the x86 kernels (AVX2, AVX-512) are not
# built: every solve runs the portable loops, and the vector model form's batches lower to NEON.
# The same warnings as the other stages (-Wall -Wextra -Wpedantic -Werror).
#
# Not run here, and why:
#   - test_vehicle_files (it links libmatio, which exists as an arm64 Debian package only with
#     a multiarch installation) and the study program (the same);
#   - test_resources' thread-limit and peak-memory cases: under qemu-user the emulator's own
#     threads and memory count against the process, so they measure qemu, not dpems (its kept-
#     tables case runs).
#
# Usage: scripts/check-arm64.sh [BUILD_DIR]   (default build/ci-arm64; needs the packages
# g++-aarch64-linux-gnu and qemu-user, which scripts/install-deps.sh installs on amd64)
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
out="${1:-$root/build/ci-arm64}"
cxx=aarch64-linux-gnu-g++
qemu=qemu-aarch64
sysroot=/usr/aarch64-linux-gnu
for tool in "$cxx" "$qemu"; do
  if ! command -v "$tool" >/dev/null 2>&1; then
    echo "check-arm64: expected $tool on PATH, got nothing. Hint: run scripts/install-deps.sh" \
         "(packages g++-aarch64-linux-gnu and qemu-user)" >&2
    exit 1
  fi
done
mkdir -p "$out/include"
# Catch2 is header-only: its folder alone (all of /usr/include would mix the host's C library
# headers into the cross build)
ln -sfn /usr/include/catch2 "$out/include/catch2"
set_flags() {  # the compile flags, as the array `flags`
  flags=(-std=c++20 -O2 -Wall -Wextra -Wpedantic -Werror -pthread
         -I"$root/include" -I"$root/examples" -isystem /usr/include/eigen3 -isystem "$out/include"
         "-DDPEMS_DATA_DIR=\"$root/data\"" "-DDPEMS_SOURCE_DIR=\"$root\"")
}
jobs="$(nproc)"
# run-tests.sh exports this on an AVX-512 host so that the x86 stages fail if the AVX-512 kernel
# did not run; on AArch64 no x86 kernel exists
unset DPEMS_EXPECT_AVX512

# test name, then the Catch2 test filter ('' = every case)
tests=(
  "test_grid|" "test_known_answers|" "test_two_tanks|" "test_invariants|" "test_errors|"
  "test_hev_components|" "test_hev_studies|" "test_properties|" "test_final_state|"
  "test_kernels|" "test_pipeline|" "test_pipeline_targets|" "test_hev_docs|" "test_simd|"
  "test_resources|kept tables*"
)

echo "check-arm64: $($cxx --version | head -1)"
printf '#define CATCH_CONFIG_MAIN\n#include <catch2/catch.hpp>\n' > "$out/catch_main.cpp"
"$cxx" -std=c++20 -O1 -isystem "$out/include" -c "$out/catch_main.cpp" -o "$out/catch_main.o"

build_one() {  # NAME: compile tests/NAME.cpp (test_simd as CMake builds it: no FMA contraction)
  local flags extra=()
  set_flags
  [ "$1" = test_simd ] && extra=(-ffp-contract=off)
  if ! "$cxx" "${flags[@]}" "${extra[@]}" "$root/tests/$1.cpp" "$out/catch_main.o" \
       -o "$out/$1" > "$out/$1.build.log" 2>&1; then
    cat "$out/$1.build.log" >&2
    echo "check-arm64: $1 does not build for AArch64" >&2
    return 1
  fi
  echo "check-arm64: built $1"
}
run_one() {  # NAME FILTER: run it under qemu (15 minutes at most)
  local filter=()
  [ -n "$2" ] && filter=("$2")
  if ! (cd "$out" && timeout 900 "$qemu" -L "$sysroot" "./$1" "${filter[@]}" \
        > "$out/$1.run.log" 2>&1); then
    cat "$out/$1.run.log" >&2
    echo "check-arm64: $1 failed on AArch64 (qemu)" >&2
    return 1
  fi
  echo "check-arm64: $1: $(tail -2 "$out/$1.run.log" | tr -s '\n' ' ')"
}
export -f set_flags build_one run_one
export cxx qemu sysroot out root

for t in "${tests[@]}"; do printf '%s\0' "${t%%|*}"; done |
  xargs -0 -n 1 -P "$jobs" bash -c 'build_one "$0"' ||
  { echo "check-arm64: build failed" >&2; exit 1; }
for t in "${tests[@]}"; do printf '%s\0%s\0' "${t%%|*}" "${t#*|}"; done |
  xargs -0 -n 2 -P "$jobs" bash -c 'run_one "$0" "$1"' ||
  { echo "check-arm64: a test failed" >&2; exit 1; }

# the README's quick start, built and run as a user would, prints what the README says
set_flags
"$cxx" "${flags[@]}" "$root/examples/quick_start.cpp" -o "$out/quick_start"
got="$("$qemu" -L "$sysroot" "$out/quick_start")"
want="optimal, cost 0.2500, u = 0.25 0.25 0.25 0.25"
if [ "$got" != "$want" ]; then
  echo "check-arm64: quick_start: expected '$want', got '$got'" >&2
  exit 1
fi
echo "check-arm64: quick_start prints '$got'"
echo "check-arm64: every AArch64 test passed"
