#!/usr/bin/env bash
# Makes the pictures of docs/shape.md: the shape presets on a generated tube and on the Horse's
# front knee, plain LBS beside the default method and the four presets, coloured by displacement
# (each panel's colour scale is its own bake's). Contact handling is off, so that each preset's own
# bulge shows (docs/shape.md, "Known problems").
#   docs/shape-tube.png        volskin synth tube, clip bend, frame 20
#   docs/shape-horse-knee.png  the Quaternius Horse, Gallop_Jump frame 8, articulation zones
#   docs/shape-frames.png      the same Horse with rubber, its zone frames drawn (#frames=1)
# Usage: scripts/shape-pictures.sh   (after a build and scripts/install-deps.sh; needs the shared data)
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
bin=${VOLSKIN_BUILD_DIR:-build}/volskin
data=${VOLSKIN_DATA:-../shared/data}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
presets="none isotropic rubber muscle folds"

# pictures NAME STATE SHOT_OPTIONS…: one shot of the LBS copy, one of each bake's corrected copy, composed.
pictures() {
  local name=$1 state=$2
  shift 2
  node scripts/shape_shot.mjs "$work/$name-none/index.html" --hash "$state" --copy lbs --size 1630x827 --view-only \
    --screenshot "$work/$name-lbs.png" "$@" > /dev/null
  local panels=("$work/$name-lbs.png@0.3,0.7=plain LBS")
  for s in $presets; do
    node scripts/shape_shot.mjs "$work/$name-$s/index.html" --hash "$state" --size 1630x827 --view-only \
      --screenshot "$work/$name-$s.png" "$@" > /dev/null
    panels+=("$work/$name-$s.png@0.3,0.7=$([ "$s" = none ] && echo 'gradient (default)' || echo "$s")")
  done
  node tests/tools/compose_png.mjs "docs/shape-$name.png" --size 1500x400 "${panels[@]}" > /dev/null
}

"$bin" synth tube -o "$work/tube.glb" > /dev/null
for s in $presets; do "$bin" preview "$work/tube.glb" -o "$work/tube-$s" --clip bend --shape "$s" --contact off -q; done
pictures tube "#clip=bend&frame=20&colour=displacement&paused" --from 0,0.25,1 --distance 1.7

for s in $presets; do
  "$bin" preview "$data/quaternius/Horse.glb" -o "$work/horse-knee-$s" --clip 'AnimalArmature|Gallop_Jump' \
    --regions joints --shape "$s" --contact off -q
done
pictures horse-knee "#clip=Gallop_Jump&frame=8&colour=displacement&paused" --bone FrontLowerLegL --from 1,0.1,0.2 --distance 0.3
# The zone frames of the rubber preset on the whole Horse (docs/shape.md, "Seeing a preset's effect").
node scripts/shape_shot.mjs "$work/horse-knee-rubber/index.html" --hash "#clip=Gallop_Jump&frame=8&colour=displacement&frames=1&paused" \
  --size 1330x780 --from -1,0.3,0.55 --distance 1.05 --screenshot docs/shape-frames.png > /dev/null
ls -l docs/shape-*.png
