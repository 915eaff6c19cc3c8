// The figures the README's pictures quote, read from the bakes' report.json and frames.csv.
// Usage: node scripts/readme_figures.mjs worst-frame BAKE_DIR   → the frame where plain LBS changes
//                                                                 the whole creature's volume most
//        node scripts/readme_figures.mjs summary WORK_DIR OUT.json → writes OUT.json, prints Markdown
// WORK_DIR holds the bakes scripts/readme-pictures.sh makes: tube/, horse/, horse-regions/.
import { readFileSync, writeFileSync } from 'node:fs';
import path from 'node:path';

const [mode, dir, out] = process.argv.slice(2);

function frames(bake) {
  const [header, ...rows] = readFileSync(path.join(bake, 'frames.csv'), 'utf8').trim().split('\n');
  const names = header.split(',');
  return rows.map((row) => Object.fromEntries(row.split(',').map((v, i) => [names[i], v])));
}

/// Per frame of the first clip: the whole creature's LBS and corrected volume over its rest volume.
function wholeCreature(bake) {
  const byFrame = new Map();
  for (const f of frames(bake)) {
    const s = byFrame.get(f.frame) || {rest: 0, lbs: 0, corrected: 0, target: 0};
    s.rest += Number(f.rest_volume), s.lbs += Number(f.lbs_volume);
    s.corrected += Number(f.corrected_volume), s.target += Number(f.target_volume);
    byFrame.set(f.frame, s);
  }
  return [...byFrame].map(([frame, s]) => ({frame: Number(frame), lbs: s.lbs / s.rest - 1, corrected: s.corrected / s.target - 1}));
}

function worstFrame(bake) {
  return wholeCreature(bake).reduce((a, b) => (Math.abs(b.lbs) > Math.abs(a.lbs) ? b : a)).frame;
}

/// The picture's figures for one bake: its one clip, the worst LBS frame, and the report's figures.
function clipFigures(bake) {
  const report = JSON.parse(readFileSync(path.join(bake, 'report.json'), 'utf8'));
  const clip = report.clips[0];
  const frame = worstFrame(bake);
  const at = wholeCreature(bake).find((f) => f.frame === frame);
  return {clip: clip.name, frames: clip.frames, worst_frame: frame, lbs_volume_change_at_worst_frame: at.lbs,
          lbs_volume_change_max: Math.max(Math.abs(clip.lbs_volume_ratio_min - 1), Math.abs(clip.lbs_volume_ratio_max - 1)),
          max_volume_error: clip.max_volume_error, max_region_volume_error: clip.max_region_volume_error,
          max_displacement_fraction: clip.max_displacement_fraction, efficiency_max: clip.efficiency.max,
          method: report.settings.method ?? null};
}

/// Per region of a bake: rest volume, worst LBS and corrected region errors, largest displacement.
function regionTable(bake) {
  const report = JSON.parse(readFileSync(path.join(bake, 'report.json'), 'utf8'));
  const rows = report.regions.filter((r) => r.corrected).map((r) => ({name: r.name, rest_volume: r.rest_volume,
    movable_share: r.movable_share, lbs_error: 0, corrected_error: 0, displacement_fraction: 0}));
  for (const f of frames(bake)) {
    const row = rows.find((r) => r.name === f.region);
    if (!row) continue;
    row.lbs_error = Math.max(row.lbs_error, Math.abs(Number(f.lbs_ratio) - 1));
    row.corrected_error = Math.max(row.corrected_error, Math.abs(Number(f.corrected_relative_error)));
    row.displacement_fraction = Math.max(row.displacement_fraction, Number(f.displacement_fraction));
  }
  return rows;
}

const pct = (x, digits = 1) => `${(100 * x).toFixed(digits)} %`;
const sci = (x) => (x === 0 ? '0' : x.toExponential(0).replace('e', 'e'));

if (mode === 'worst-frame') {
  console.log(worstFrame(dir));
} else if (mode === 'summary') {
  const figures = {
    tube: clipFigures(path.join(dir, 'tube')),
    horse: clipFigures(path.join(dir, 'horse')),
    horse_regions: {...clipFigures(path.join(dir, 'horse-regions')), regions: regionTable(path.join(dir, 'horse-regions'))},
    horse_global: {...clipFigures(path.join(dir, 'horse')), regions: regionTable(path.join(dir, 'horse'))},
  };
  // horse-global-regions: the global bake's glTF played and measured per region (--method none):
  // its "LBS" volumes are the globally corrected shape's, to the morph targets' tolerance.
  const globalRegions = regionTable(path.join(dir, 'horse-global-regions'));
  for (const r of figures.horse_regions.regions)
    r.global_mode_error = globalRegions.find((g) => g.name === r.name)?.lbs_error ?? null;
  figures.horse_global.measured_per_region_whole_error = clipFigures(path.join(dir, 'horse-global-regions')).lbs_volume_change_max;
  writeFileSync(out, JSON.stringify(figures, null, 2) + '\n');
  for (const key of ['tube', 'horse', 'horse_regions']) {
    const f = figures[key];
    console.log(`${key}: ${f.clip}, frame ${f.worst_frame}: LBS ${pct(f.lbs_volume_change_at_worst_frame, 2)} ` +
                `(clip max ${pct(f.lbs_volume_change_max, 2)}), corrected max |V/V0-1| ${sci(f.max_volume_error)} ` +
                `(worst region ${sci(f.max_region_volume_error)}), largest displacement ${pct(f.max_displacement_fraction, 2)} of the diagonal`);
  }
  console.log('\n| region | rest volume | LBS worst | global mode worst | region mode worst | largest step (diagonal) | movable share |');
  console.log('| --- | ---: | ---: | ---: | ---: | ---: | ---: |');
  for (const [label, rows] of [['', figures.horse_regions.regions], ['global: ', figures.horse_global.regions]])
    for (const r of rows)
      console.log(`| ${label}${r.name} | ${r.rest_volume.toPrecision(4)} | ${pct(r.lbs_error)} | ` +
                  `${r.global_mode_error == null ? '' : pct(r.global_mode_error)} | ${sci(r.corrected_error)} | ` +
                  `${pct(r.displacement_fraction, 2)} | ${pct(r.movable_share, 0)} |`);
  console.log(`(the global glTF measured whole: ${sci(figures.horse_global.measured_per_region_whole_error)})`);
} else {
  console.log('usage: node scripts/readme_figures.mjs worst-frame BAKE_DIR | summary WORK_DIR OUT.json');
  process.exit(2);
}
