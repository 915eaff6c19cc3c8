#!/usr/bin/env bash
# Installs every Debian package (and the npm glTF validator) that volskin needs, and every tool
# its tests use: chromium (preview page), slurm-wlm and munge (the local Slurm cluster of
# slurm_test), bsdutils (`script`, a terminal for batch_test), doxygen (the API reference: the
# `docs` target, built in CI), pybind11, the system Python's headers, numpy and pytest (the Python
# module and python_test), blender (the add-on's test).
# Idempotent: packages already present are left as they are.
# --clang (or --fuzz) also installs clang, its libFuzzer/sanitizer runtimes and jq: CI's sanitizer
# leg (.ci/run) and the fuzzers (fuzz/README.md) build with it.
set -euo pipefail

packages=(
  build-essential cmake pkg-config
  libcgal-dev libgmp-dev libmpfr-dev libeigen3-dev libopenmesh-dev libtbb-dev
  libboost-test-dev libtinygltf-dev libcli11-dev nlohmann-json3-dev libfmt-dev
  libbenchmark-dev doxygen
  chromium
  slurm-wlm munge bsdutils
  pybind11-dev python3-dev python3-numpy python3-pytest
  blender
)
case "${1:-}" in
  --clang|--fuzz) packages+=(clang libclang-rt-14-dev jq) ;;
  "") ;;
  *) echo "install-deps.sh: unknown option '$1' (--clang, --fuzz)" >&2; exit 2 ;;
esac
# Node.js may come from another package (which bundles npm); only ask Debian for it when absent.
if ! command -v npm >/dev/null 2>&1; then packages+=(nodejs npm); fi

sudo_cmd=()
if [ "$(id -u)" -ne 0 ]; then sudo_cmd=(sudo); fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ "${#missing[@]}" -gt 0 ]; then
  echo "volskin: installing ${missing[*]}"
  "${sudo_cmd[@]}" apt-get update -q
  DEBIAN_FRONTEND=noninteractive "${sudo_cmd[@]}" apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# The Khronos glTF Validator (an npm library) checks written files in the tests. It goes into
# .deps/validator inside the checkout, where tests/tools/gltf_validate.mjs finds it.
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
if [ ! -f "$root/.deps/validator/node_modules/gltf-validator/package.json" ]; then
  mkdir -p "$root/.deps/validator"
  npm install --no-fund --no-audit --silent --prefix "$root/.deps/validator" gltf-validator >/dev/null 2>&1 \
    || echo "volskin: warning: could not install the npm package gltf-validator; validator tests will be skipped" >&2
fi

# The preview page (volskin preview, bake --preview) plays the bake with three.js, which volskin
# copies into each preview folder from .deps/three (never into the repository). Its browser test
# drives Debian's chromium (installed above) with puppeteer-core from .deps/browser; puppeteer-core
# never downloads a browser of its own.
npm_install() {  # folder package marker
  if [ ! -f "$root/.deps/$1/node_modules/$3/package.json" ]; then
    mkdir -p "$root/.deps/$1"
    npm install --no-fund --no-audit --silent --prefix "$root/.deps/$1" "$2" >/dev/null 2>&1 \
      || echo "volskin: warning: could not install the npm package $2; the preview tests will be skipped" >&2
  fi
}
npm_install three three@0.187 three
npm_install browser puppeteer-core@24 puppeteer-core
