#!/usr/bin/env bash
# Writes the fuzzers' seed corpora into OUT/{gltf,region_mesh,region_settings}: the shared
# sample assets (../shared/data, or $VOLSKIN_DATA; the small ones), the embedded sample creature
# data/limb.glb, what volskin itself writes from them (baked .glb/.gltf, segmented .om: bones for each, sdf for the limb), .gltf
# files with their buffers moved to external files, and the small seeds committed in
# fuzz/seeds/. Nothing here is committed: the corpora are rebuilt on demand.
# Usage: fuzz/make-seeds.sh VOLSKIN_BINARY OUT
set -euo pipefail
app=$(realpath "$1")
out=$2
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
data=${VOLSKIN_DATA:-$root/../shared/data}
mkdir -p "$out"/{gltf,region_mesh,region_settings}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

marker() { printf '\n#volskin-fuzz-file %s\n' "$1"; }
# A .gltf whose base64 buffers become external files NAME_k.bin, bundled as one fuzz input.
externalise() {  # input.gltf name
  local json=$work/$2.gltf n k
  n=$(jq '.buffers | length' "$1")
  jq '.buffers |= (to_entries | map(.value.uri = "'"$2"'_\(.key).bin" | .value))' "$1" > "$json"
  cp "$json" "$out/gltf/$2-external"
  for ((k = 0; k < n; ++k)); do
    marker "$2_$k.bin" >> "$out/gltf/$2-external"
    jq -r ".buffers[$k].uri" "$1" | sed 's/^data:[^,]*,//' | base64 -d >> "$out/gltf/$2-external"
  done
}

assets=("$root/data/limb.glb")
for f in khronos/SimpleSkin.gltf khronos/RiggedFigure.glb khronos/Fox.glb; do
  if [ -f "$data/$f" ]; then assets+=("$data/$f"); else echo "make-seeds: $data/$f not found, left out" >&2; fi
done
for a in "${assets[@]}"; do
  name=$(basename "${a%.*}")
  cp "$a" "$out/gltf/$name.${a##*.}"
  "$app" bake "$a" -o "$work/$name" --format glb,gltf -q --fps 5
  cp "$work/$name/$name.volskin.glb" "$out/gltf/$name-baked.glb"
  cp "$work/$name/$name.volskin.gltf" "$out/gltf/$name-baked.gltf"
  [ "${a##*.}" = gltf ] && externalise "$a" "$name"
  externalise "$work/$name/$name.volskin.gltf" "$name-baked"
  "$app" segment "$a" -o "$out/region_mesh/$name-bones.om" --method bones >/dev/null
done
# one sdf segmentation (slow on the larger assets): the .om format is the same, the regions differ
[ -f "$out/region_mesh/limb-sdf.om" ] || "$app" segment "$root/data/limb.glb" -o "$out/region_mesh/limb-sdf.om" >/dev/null 2>&1 || true
# per-region settings stored with the regions (format 2)
"$app" segment "$root/data/limb.glb" -o "$out/region_mesh/limb-bones-settings.om" --method bones --correction normal \
  --strength 0.5 --gamma-exponent 2 --gamma-floor 0.1 >/dev/null
cp "$root"/fuzz/seeds/region_settings/*.json "$out/region_settings/"
echo "make-seeds: $(ls "$out/gltf" | wc -l) glTF, $(ls "$out/region_mesh" | wc -l) .om, $(ls "$out/region_settings" | wc -l) settings seeds in $out"
