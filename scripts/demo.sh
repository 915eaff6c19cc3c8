#!/usr/bin/env bash
# Installs what volskin needs, builds it, and bakes the embedded default creature, the generated
# quadruped in data/ (the README's first command). The result lands in out/quadruped/, with the
# preview page out/quadruped/index.html.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bash scripts/install-deps.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j "$(nproc)" --target volskin
build/volskin info data/quadruped.glb
build/volskin bake data/quadruped.glb -o out/quadruped --format glb,pc2 --preview
