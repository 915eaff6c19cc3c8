#!/usr/bin/env bash
# Makes docs/preview.png, the README's picture of the preview page: by default the Khronos Fox
# (shared data folder) in its "Run" clip at the frame where plain LBS loses the most volume.
# Usage: scripts/preview-screenshot.sh [ASSET] [PAGE_STATE] [PNG]   (after a build and install-deps.sh)
# PAGE_STATE is the page's address fragment, e.g. '#clip=Run&frame=worst&colour=displacement'.
# VOLSKIN_PREVIEW_ARGS: extra bake options for `volskin preview`, e.g. '--segment bones'.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
asset=${1:-${VOLSKIN_DATA:-../shared/data}/khronos/Fox.glb}
state=${2:-'#clip=Run&frame=worst&colour=displacement'}
png=${3:-docs/preview.png}
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# shellcheck disable=SC2086  # the extra options are words on purpose
"${VOLSKIN_BUILD_DIR:-build}/volskin" preview "$asset" -o "$out/page" -q ${VOLSKIN_PREVIEW_ARGS:-}
node tests/tools/preview_check.mjs "$out/page/index.html" --screenshot "$png" --hash "$state" > "$out/check.json" \
  || { cat "$out/check.json" >&2; exit 1; }
echo "wrote $png"
