#!/usr/bin/env bash
# Installs what volskin needs, builds it, and bakes the embedded sample creature in data/
# (the README's first command). The result lands in out/limb/.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)" --target volskin
build/volskin info data/limb.glb
build/volskin bake data/limb.glb -o out/limb --format glb,pc2
