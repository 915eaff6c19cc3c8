#!/usr/bin/env bash
# Makes the README's pictures under docs/ in one go, and docs/pictures.json with the figures their
# captions quote (read from the bakes' report.json and frames.csv by scripts/readme_figures.mjs,
# which also prints them and the region table):
#   docs/preview.png        the preview page: the Khronos Fox (scripts/preview-screenshot.sh)
#   docs/tube.png           a generated tube (volskin synth tube) at the worst frame of its `bend`
#                           clip: plain LBS | corrected, coloured by displacement
#   docs/horse.png          the Quaternius Horse at the worst frame of Gallop_Jump, the same way
#   docs/horse-pieces.png   the Horse's SDF regions as closed pieces with their caps (segment --pieces)
#   docs/horse-regions.png  that frame again: plain LBS | region mode (--regions, coloured by
#                           region) | global mode (coloured by displacement); and, per region, the
#                           volume errors of both modes (the global bake's glTF measured per region)
#   docs/wolf-zones.png     the Quaternius Wolf from above, Jump_ToIdle frame 7: plain LBS | global
#                           mode | articulation zones (--regions joints), each copy centred
# Usage: scripts/readme-pictures.sh   (after a build and scripts/install-deps.sh; needs the shared data)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin=${VOLSKIN_BUILD_DIR:-build}/volskin
data=${VOLSKIN_DATA:-../shared/data}
horse=$data/quaternius/Horse.glb
clip='AnimalArmature|Gallop_Jump'
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# shot PAGE_DIR PAGE_STATE PNG: the 3D view of a preview page (1200 × 600).
shot() {
  node tests/tools/preview_check.mjs "$1/index.html" --view-only --size 1630x827 --hash "$2" --screenshot "$3" \
    > "$work/check.json" || { cat "$work/check.json" >&2; exit 1; }
}

bash scripts/preview-screenshot.sh

"$bin" synth tube -o "$work/tube.glb" > /dev/null
"$bin" preview "$work/tube.glb" -o "$work/tube" --clip bend -q
shot "$work/tube" "#clip=bend&frame=$(node scripts/readme_figures.mjs worst-frame "$work/tube")&colour=displacement" "$work/tube.png"
node tests/tools/compose_png.mjs docs/tube.png --size 1200x600 "$work/tube.png@0,0.5=plain LBS" \
  "$work/tube.png@0.5,1=corrected (volskin, default method)" > /dev/null

"$bin" preview "$horse" -o "$work/horse" --clip "$clip" -q
frame=$(node scripts/readme_figures.mjs worst-frame "$work/horse")
shot "$work/horse" "#clip=Gallop_Jump&frame=$frame&colour=displacement" docs/horse.png

"$bin" segment "$horse" -o "$work/horse.om" --method sdf --pieces "$work/horse-pieces.ply" --explode 0.4 --json > "$work/segment.json"
regions=$(node -e 'console.log(JSON.parse(require("fs").readFileSync(process.argv[1])).regions.length)' "$work/segment.json")
node tests/tools/render_pieces.mjs "$work/horse-pieces.ply" --screenshot docs/horse-pieces.png --size 1200x600 --up z > "$work/pieces.json" \
  || { cat "$work/pieces.json" >&2; exit 1; }

"$bin" preview "$horse" -o "$work/horse-regions" --clip "$clip" --regions "$work/horse.om" -q
shot "$work/horse-regions" "#clip=Gallop_Jump&frame=$frame&colour=region" "$work/regions.png"
node tests/tools/compose_png.mjs docs/horse-regions.png --size 1200x600 \
  "docs/horse.png@0,0.5=plain LBS" "$work/regions.png@0.5,1=region mode ($regions SDF regions)" \
  "docs/horse.png@0.5,1=global mode" > /dev/null

# Global mode's effect on each region: the globally corrected glTF (LBS + its corrective morph
# targets, 1e-4 tolerance) measured region by region without correcting it.
"$bin" bake "$work/horse/Horse.volskin.glb" -o "$work/horse-global-regions" --regions "$work/horse.om" \
  --method none --clip "$clip" --format glb -q
# The Wolf from above: three bakes of one clip (strength 0 is plain LBS), each page's corrected copy alone.
wolf=$data/quaternius/Wolf.glb
for mode in lbs global zones; do
  case $mode in
    lbs) extra=(--strength 0) ;;
    global) extra=() ;;
    zones) extra=(--regions joints) ;;
  esac
  "$bin" preview "$wolf" -o "$work/wolf-$mode" --clip 'AnimalArmature|Jump_ToIdle' -q "${extra[@]}"
  shot "$work/wolf-$mode" "#clip=Jump_ToIdle&frame=7&camera=top&view=overlay&labels=0&paused" "$work/wolf-$mode.png"
done
node tests/tools/compose_png.mjs docs/wolf-zones.png --size 1500x330 "$work/wolf-lbs.png@0.1,0.9=plain LBS" \
  "$work/wolf-global.png@0.1,0.9=global mode (one volume)" "$work/wolf-zones.png@0.1,0.9=articulation zones" > /dev/null

node scripts/readme_figures.mjs summary "$work" docs/pictures.json
ls -l docs/*.png
