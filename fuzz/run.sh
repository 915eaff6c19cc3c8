#!/usr/bin/env bash
# Builds the fuzzers (clang, ASan + UBSan, in build-fuzz/), makes the seed corpora and runs one
# target for SECONDS (default 600). New inputs go to build-fuzz/corpus/TARGET, crashes to
# build-fuzz/findings/TARGET. Usage: fuzz/run.sh gltf|region_mesh|region_settings [SECONDS] [libFuzzer flags…]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
target=$1
seconds=${2:-600}
shift $(( $# >= 2 ? 2 : 1 ))
build=${VOLSKIN_FUZZ_BUILD_DIR:-$root/build-fuzz}
if [ ! -f "$build/CMakeCache.txt" ]; then
  cmake -S "$root" -B "$build" -DCMAKE_CXX_COMPILER=clang++ -DVOLSKIN_FUZZ=ON \
    -DVOLSKIN_BUILD_TESTS=OFF -DVOLSKIN_BUILD_BENCH=OFF \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g" >/dev/null
fi
if [ -d "$build/seeds" ]; then
  cmake --build "$build" -j "${VOLSKIN_JOBS:-2}" --target "${target}_fuzzer"
else
  cmake --build "$build" -j "${VOLSKIN_JOBS:-2}" --target volskin "${target}_fuzzer"
  ASAN_OPTIONS=detect_leaks=0 bash "$root/fuzz/make-seeds.sh" "$build/volskin" "$build/seeds"
fi
mkdir -p "$build/corpus/$target" "$build/findings/$target"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:allocator_may_return_null=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
exec "$build/fuzz/${target}_fuzzer" "$build/corpus/$target" "$build/seeds/$target" \
  -dict="$root/fuzz/$target.dict" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2560 \
  -artifact_prefix="$build/findings/$target/" -print_final_stats=1 "$@"
