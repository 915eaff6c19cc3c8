#!/usr/bin/env bash
# Configures, builds and runs the whole test suite (the README's test command).
# VOLSKIN_WARNINGS_AS_ERRORS=ON in the environment turns warnings into errors (CI does this).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
build=${VOLSKIN_BUILD_DIR:-build}
jobs=${VOLSKIN_JOBS:-$(nproc)}
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release \
  -DVOLSKIN_WARNINGS_AS_ERRORS="${VOLSKIN_WARNINGS_AS_ERRORS:-OFF}" >/dev/null
cmake --build "$build" -j "$jobs"
ctest --test-dir "$build" --output-on-failure -j "$jobs"
