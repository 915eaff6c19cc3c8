#!/usr/bin/env bash
# Configures, builds and runs the whole test suite (the README's test command).
# Environment:
#   VOLSKIN_BUILD_TYPE         CMake build type, default Release (Debug keeps every assert on)
#   VOLSKIN_BUILD_DIR          build folder, default build
#   VOLSKIN_JOBS               parallel build and test jobs, default nproc
#   VOLSKIN_WARNINGS_AS_ERRORS ON turns warnings into errors (CI does this)
#   VOLSKIN_CMAKE_ARGS         further configure arguments, split at spaces (CI's sanitizer leg:
#                              "-DVOLSKIN_SANITIZE=address,undefined …"; see .ci/run)
#   VOLSKIN_CTEST_ARGS         further ctest arguments, split at spaces (e.g. "-E slow_test")
#   VOLSKIN_REQUIRE_DATA       1: a test that would skip for a missing shared asset or tool fails
# After ctest, one line says which tests skipped something and why ("skipped: none" when nothing
# was), from the log every test::skip() appends to ($build/skipped.log).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
build=${VOLSKIN_BUILD_DIR:-build}
build_type=${VOLSKIN_BUILD_TYPE:-Release}
jobs=${VOLSKIN_JOBS:-$(nproc)}
read -r -a extra_args <<< "${VOLSKIN_CMAKE_ARGS:-}"
read -r -a ctest_args <<< "${VOLSKIN_CTEST_ARGS:-}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE="$build_type" \
  -DVOLSKIN_WARNINGS_AS_ERRORS="${VOLSKIN_WARNINGS_AS_ERRORS:-OFF}" "${extra_args[@]}" >/dev/null
cmake --build "$build" -j "$jobs"
export VOLSKIN_SKIP_LOG
VOLSKIN_SKIP_LOG="$(cd "$build" && pwd)/skipped.log"
rm -f "$VOLSKIN_SKIP_LOG"
status=0
ctest --test-dir "$build" --output-on-failure -j "$jobs" "${ctest_args[@]}" || status=$?
if [ -s "$VOLSKIN_SKIP_LOG" ]; then
  echo "skipped: $(wc -l < "$VOLSKIN_SKIP_LOG") — $(sort -u "$VOLSKIN_SKIP_LOG" | paste -sd ';' | sed 's/;/; /g')"
else
  echo "skipped: none"
fi
exit "$status"
