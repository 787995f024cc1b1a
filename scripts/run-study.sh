#!/usr/bin/env bash
# Installs the dependencies, builds the study program and runs the reference PHEV study
# (studies A, B and C of the paper). Arguments are passed to phev_study (see --help).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build/release"
exe="$build/examples/phev_study"
for arg in "$@"; do
  if [[ "$arg" == "-h" || "$arg" == "--help" ]]; then
    # the help needs the program; it is built first (into build/release) when it is not there
    if [[ -x "$exe" ]]; then exec "$exe" --help; fi
    echo "run-study.sh: phev_study is not built yet: installing what is missing and building" \
      "it into $build first (a few minutes), then its --help" >&2
    break
  fi
done
"$root/scripts/install-deps.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDPEMS_BUILD_TESTS=OFF >/dev/null
cmake --build "$build" --target phev_study
cd "$root"
exec "$exe" "$@"
