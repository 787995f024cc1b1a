#!/usr/bin/env bash
# Installs what dpems needs on Debian 12 from Debian's packages (and nothing else).
# Safe to run again: packages already present are left as they are.
set -euo pipefail

packages=(
  cmake ninja-build g++ clang           # build tools (g++ 12, clang 14)
  libeigen3-dev                         # Eigen 3.4 (the library's one dependency)
  catch2                                # Catch2 v2.13 (tests)
  libcli11-dev nlohmann-json3-dev       # CLI11, nlohmann-json: the study program (header-only)
  libmatio-dev                          # MATLAB .mat files (v5, v7.3 via HDF5): study program, tests
  doxygen                               # the reference manual (target dpems_docs)
  libbenchmark-dev                      # Google Benchmark (benchmarks)
  gnuplot-nox                           # plots of the study program (optional at run time)
  parallel                              # GNU parallel: the sharded-sweep test (docs/sweeps.md)
  slurm-wlm munge                       # a one-node Slurm cluster: the job-array sweep test
  clang-tidy valgrind libclang-rt-14-dev # the test suite's analysers and libFuzzer runtime
)
# another CPU: the test suite cross-built for 64-bit ARM and run under qemu-user
# (scripts/check-arm64.sh; Debian's cross compiler exists for amd64 hosts)
if [ "$(dpkg --print-architecture)" = amd64 ]; then
  packages+=(g++-aarch64-linux-gnu qemu-user)
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all packages present"
  exit 0
fi

if [ "$(id -u)" -eq 0 ]; then
  SUDO=()
elif command -v sudo >/dev/null 2>&1; then
  SUDO=(sudo)
else
  echo "install-deps: missing packages: ${missing[*]}" >&2
  echo "install-deps: expected to run as root or with sudo available, got neither." \
       "Hint: run this script as root." >&2
  exit 1
fi
echo "install-deps: installing ${missing[*]}"
"${SUDO[@]}" apt-get update -qq
DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}"
