#!/usr/bin/env bash
# Installs the dependencies, then builds and runs the whole test suite:
#   1. g++ 12, Release, -Wall -Wextra -Wpedantic -Werror: every test, the examples, the packaging
#      tests, and the benchmarks once in smoke mode, then the reference manual (dpems_docs,
#      Doxygen with warnings as errors); with -march=native when the CPU has AVX-512
#      (F and DQ), so that the AVX-512 kernel is also built as plain native code (the other
#      stages build it with target attributes and dispatch to it at run time);
#   2. clang 14, Release, the same warnings: the examples and the kernel and SIMD tests (the
#      code whose speed depends on the optimiser);
#   3. clang 14 with AddressSanitizer + UndefinedBehaviorSanitizer (-fno-sanitize-recover=all),
#      at -O1 -g1, the same warnings: every test;
#   4. g++ with ThreadSanitizer: the multi-threaded tests;
#   5. another CPU: the test suite cross-built for 64-bit ARM (AArch64) with g++ 12 and run
#      under qemu-user, where the x86 kernels are not built (scripts/check-arm64.sh; amd64
#      hosts);
#   6. valgrind memcheck on two examples, clang-tidy on the headers, and libFuzzer on every file
#      parser and on phev_study's argument parser for FUZZ_SECONDS (default 20) seconds each,
#      as many at once as there are cores.
# Stages 2 and 3 build the suite once with clang, sanitized (which covers clang's warnings too),
# instead of a full clang Release build and a full g++ ASan build: CI time is measured in
# docs/performance-log.md ("Session 8").
# The gcc stage alone runs the sweep tests (ctest label "sweep", GNU parallel, and as root a
# one-node Slurm cluster; issue 15).
# The gcc stage runs the fault-injection suite of phev_study (ctest "phev_study faults: *"); its
# disk-full case mounts a tmpfs and needs root (it is skipped with a message otherwise).
# Prints the seconds each stage took ("=== NAME: done in Ns") and the total at the end.
# Exits non-zero on the first failure.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# stage_done NAME: the seconds since the previous stage ended (bash's SECONDS: since the start)
stage_start=0
stage_done() {
  echo "=== $1: done in $((SECONDS - stage_start))s"
  stage_start=$SECONDS
}

"$root/scripts/install-deps.sh"
stage_done install-deps
jobs="$(nproc)"

configure_build_test() {
  local name="$1"; shift
  local dir="$root/build/ci-$name"
  echo "=== $name: configure"
  cmake -S "$root" -B "$dir" -G Ninja "$@" >/dev/null
  echo "=== $name: build"
  # CI_TARGETS: the targets this stage builds (default all)
  cmake --build "$dir" -j "$jobs" ${CI_TARGETS:+--target $CI_TARGETS}
  echo "=== $name: test"
  # CTEST_EXCLUDE_LABEL: a ctest label this stage does not run (the sweep tests run in gcc only);
  # CTEST_INCLUDE: a regular expression of the tests it runs (default all)
  ctest --test-dir "$dir" --output-on-failure -j "$jobs" \
    ${CTEST_EXCLUDE_LABEL:+-LE "$CTEST_EXCLUDE_LABEL"} ${CTEST_INCLUDE:+-R "$CTEST_INCLUDE"}
}

native=OFF
if grep -qw avx512f /proc/cpuinfo && grep -qw avx512dq /proc/cpuinfo; then
  native=ON
  # every stage: test_kernels fails if the AVX-512 kernel was not built or not used (the
  # portable builds dispatch to it at run time on this CPU)
  export DPEMS_EXPECT_AVX512=1
fi
# as root the Slurm job-array test must run (a missing Slurm fails it instead of skipping it)
if [ "$(id -u)" -eq 0 ]; then export DPEMS_EXPECT_SLURM=1; fi
configure_build_test gcc -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=g++ \
  -DDPEMS_BUILD_BENCHMARKS=ON -DDPEMS_BENCHMARK_SMOKE_TEST=ON -DDPEMS_NATIVE=$native
stage_done gcc
echo "=== gcc: reference manual (Doxygen, warnings are errors)"
cmake --build "$root/build/ci-gcc" --target dpems_docs
stage_done docs
# the examples (valgrind below runs two of them) and the tests of the optimised kernels
CI_TARGETS="test_kernels test_simd quick_start example_one_state example_two_state \
tutorial_own_model phev_study" CTEST_INCLUDE="^(test_kernels|test_simd|examples|phev_study):" \
  configure_build_test clang -DCMAKE_BUILD_TYPE=Release -DCMAKE_CXX_COMPILER=clang++ \
  -DDPEMS_PACKAGE_TESTS=OFF -DDPEMS_HEADER_TESTS=OFF
# a pattern that matched nothing would pass silently: each of these must have run
for t in test_kernels test_simd examples phev_study; do
  n="$(ctest --test-dir "$root/build/ci-clang" -N -R "^$t:" | sed -n 's/^Total Tests: //p')"
  if [ "${n:-0}" -eq 0 ]; then echo "clang: no test named '$t:...' ran" >&2; exit 1; fi
  echo "clang: $n tests '$t:...'"
done
stage_done clang
# -O1 -g1 (line tables, enough for the sanitizers' reports): half the compile time of -O2 -g
# (measured with g++ on test_errors.cpp: 56 s against 111 s)
CTEST_EXCLUDE_LABEL=sweep configure_build_test asan -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DDPEMS_SANITIZE=ON -DDPEMS_PACKAGE_TESTS=OFF -DDPEMS_BUILD_EXAMPLES=OFF -DDPEMS_HEADER_TESTS=OFF
stage_done asan

echo "=== tsan: configure, build and run the threaded tests"
tsan="$root/build/ci-tsan"
cmake -S "$root" -B "$tsan" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=g++ \
  -DDPEMS_TSAN=ON -DDPEMS_PACKAGE_TESTS=OFF -DDPEMS_BUILD_EXAMPLES=OFF -DDPEMS_HEADER_TESTS=OFF \
  >/dev/null
# the executables with tests named "...threads..." or "...NaN..." (test_pipeline_targets has none)
cmake --build "$tsan" -j "$jobs" --target test_invariants test_errors test_pipeline
TSAN_OPTIONS="halt_on_error=1" ctest --test-dir "$tsan" --output-on-failure -R "threads|NaN"
stage_done tsan

echo "=== arm64: the test suite cross-built for AArch64, run under qemu-user"
if [ "$(dpkg --print-architecture)" = amd64 ]; then
  "$root/scripts/check-arm64.sh" "$root/build/ci-arm64"
else
  echo "arm64: skipped (the cross compiler is installed on amd64 hosts only)"
fi
stage_done arm64

echo "=== valgrind memcheck"
for ex in quick_start example_one_state; do
  valgrind -q --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite \
    "$root/build/ci-clang/examples/$ex" >/dev/null  # (portable build: under valgrind, which
  # reports no AVX-512, it takes the AVX2 kernel)
  echo "valgrind: $ex clean"
done
stage_done valgrind

echo "=== clang-tidy"
"$root/scripts/clang-tidy.sh"
stage_done clang-tidy

echo "=== libFuzzer"
fuzz="$root/build/ci-fuzz"
cmake -S "$root" -B "$fuzz" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_COMPILER=clang++ \
  -DDPEMS_FUZZ=ON -DDPEMS_BUILD_TESTS=OFF -DDPEMS_BUILD_EXAMPLES=OFF >/dev/null
cmake --build "$fuzz" -j "$jobs"
FUZZ_SECONDS="${FUZZ_SECONDS:-20}" "$root/tests/fuzz/run.sh" "$fuzz"
stage_done libFuzzer

echo "=== all test configurations passed in ${SECONDS}s"
