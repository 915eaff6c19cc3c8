// Turns the scale/* entries of a Google Benchmark JSON file (bench/scale_bench.cpp) into an SVG plot
// of time per frame against vertex count (log-log, one line per series) and a Markdown table on
// stdout: time per frame, nanoseconds per vertex, the ratio of each series to lbs, and the log-log
// slope of each series (1 = linear). Times are CPU times: the benchmarks run on one thread, and
// CPU time stays meaningful on a machine shared with other work, where wall time does not.
// Usage: node scripts/scale_plot.mjs BENCH.json OUT.svg
//   BENCH.json from: build/volskin_bench --benchmark_filter='^scale/' --benchmark_out=BENCH.json
//                    --benchmark_out_format=json
import { readFileSync, writeFileSync } from 'node:fs';

const [input, output] = process.argv.slice(2);
if (!input || !output) {
  console.error('usage: node scripts/scale_plot.mjs BENCH.json OUT.svg');
  process.exit(2);
}
const report = JSON.parse(readFileSync(input, 'utf8'));
const toMicroseconds = { ns: 1e-3, us: 1, ms: 1e3, s: 1e6 };
const entries = report.benchmarks.filter((b) => b.name.startsWith('scale/'));
const hasMeans = entries.some((b) => b.aggregate_name === 'mean');
const series = new Map();  // name → [{vertices, us}]
for (const b of entries) {
  if (hasMeans ? b.aggregate_name !== 'mean' : b.run_type === 'aggregate') continue;
  const [, name] = b.run_name ? b.run_name.split('/') : b.name.split('/');
  const vertices = b.vertices;
  const us = b.cpu_time * toMicroseconds[b.time_unit ?? 'ns'];
  if (!series.has(name)) series.set(name, []);
  series.get(name).push({ vertices, us });
}
if (series.size === 0) {
  console.error(`${input}: no scale/* benchmarks`);
  process.exit(2);
}
for (const points of series.values()) points.sort((a, b) => a.vertices - b.vertices);

/// Least-squares slope of log(time) against log(vertices).
function slope(points) {
  const xs = points.map((p) => Math.log(p.vertices)), ys = points.map((p) => Math.log(p.us));
  const mx = xs.reduce((a, b) => a + b, 0) / xs.length, my = ys.reduce((a, b) => a + b, 0) / ys.length;
  let num = 0, den = 0;
  for (let i = 0; i < xs.length; ++i) num += (xs[i] - mx) * (ys[i] - my), den += (xs[i] - mx) ** 2;
  return den > 0 ? num / den : NaN;
}

// Markdown table.
const names = [...series.keys()];
const base = series.get('lbs');
const ratioNames = base ? names.filter((n) => n !== 'lbs') : [];
const allSizes = [...new Set([...series.values()].flat().map((p) => p.vertices))].sort((a, b) => a - b);
const fmtTime = (us) => (us >= 1000 ? `${(us / 1000).toFixed(us >= 1e4 ? 0 : 1)} ms` : `${us.toFixed(us >= 100 ? 0 : 1)} µs`);
let table = `| vertices | ${names.map((n) => `${n} (ns/vertex)`).join(' | ')} | ${ratioNames.map((n) => `${n} / lbs`).join(' | ')} |\n`;
table += `| ---: | ${[...names, ...ratioNames].map(() => '---:').join(' | ')} |\n`;
for (const v of allSizes) {
  const at = (n) => series.get(n).find((q) => q.vertices === v);
  const cells = names.map((n) => {
    const p = at(n);
    return p ? `${fmtTime(p.us)} (${((p.us * 1000) / p.vertices).toFixed(1)})` : '';
  });
  const ratios = ratioNames.map((n) => {
    const p = at(n), q = base.find((r) => r.vertices === v);
    return p && q ? (p.us / q.us).toFixed(1) : '';
  });
  table += `| ${v.toLocaleString('en-US')} | ${[...cells, ...ratios].join(' | ')} |\n`;
}
table += `| log-log slope | ${names.map((n) => slope(series.get(n)).toFixed(2)).join(' | ')} | ${ratioNames.map(() => '').join(' | ')} |\n`;
process.stdout.write(table);

// SVG, log-log.
const width = 720, height = 440, left = 70, right = 150, top = 30, bottom = 50;
const all = [...series.values()].flat();
const decade = (v, up) => 10 ** (up ? Math.ceil(Math.log10(v)) : Math.floor(Math.log10(v)));
const xmin = decade(Math.min(...all.map((p) => p.vertices)), false), xmax = decade(Math.max(...all.map((p) => p.vertices)), true);
const ymin = decade(Math.min(...all.map((p) => p.us)), false), ymax = decade(Math.max(...all.map((p) => p.us)), true);
const px = (v) => left + ((Math.log10(v) - Math.log10(xmin)) / (Math.log10(xmax) - Math.log10(xmin))) * (width - left - right);
const py = (us) => height - bottom - ((Math.log10(us) - Math.log10(ymin)) / (Math.log10(ymax) - Math.log10(ymin))) * (height - top - bottom);
const palette = ['#444444', '#1f77b4', '#d62728', '#2ca02c', '#9467bd', '#ff7f0e', '#8c564b'];
const label = (v) => (v >= 1e6 ? `${v / 1e6}M` : v >= 1e3 ? `${v / 1e3}k` : `${v}`);
const timeLabel = (us) => (us >= 1e6 ? `${us / 1e6} s` : us >= 1e3 ? `${us / 1e3} ms` : `${us} µs`);
let svg = `<svg xmlns="http://www.w3.org/2000/svg" width="${width}" height="${height}" font-family="sans-serif" font-size="12">\n`;
svg += `<rect width="${width}" height="${height}" fill="white"/>\n`;
svg += `<text x="${left}" y="18" font-size="14">CPU time per frame against welded vertex count (generated quadrupeds, log-log)</text>\n`;
for (let v = xmin; v <= xmax * 1.0001; v *= 10) {
  svg += `<line x1="${px(v)}" y1="${top}" x2="${px(v)}" y2="${height - bottom}" stroke="#dddddd"/>`;
  svg += `<text x="${px(v)}" y="${height - bottom + 16}" text-anchor="middle">${label(v)}</text>\n`;
}
for (let us = ymin; us <= ymax * 1.0001; us *= 10) {
  svg += `<line x1="${left}" y1="${py(us)}" x2="${width - right}" y2="${py(us)}" stroke="#dddddd"/>`;
  svg += `<text x="${left - 6}" y="${py(us) + 4}" text-anchor="end">${timeLabel(us)}</text>\n`;
}
svg += `<text x="${(left + width - right) / 2}" y="${height - 12}" text-anchor="middle">vertices</text>\n`;
names.forEach((name, i) => {
  const colour = palette[i % palette.length];
  const points = series.get(name);
  svg += `<polyline fill="none" stroke="${colour}" stroke-width="2" points="${points.map((p) => `${px(p.vertices).toFixed(1)},${py(p.us).toFixed(1)}`).join(' ')}"/>\n`;
  for (const p of points) svg += `<circle cx="${px(p.vertices).toFixed(1)}" cy="${py(p.us).toFixed(1)}" r="3" fill="${colour}"/>`;
  const y = top + 16 + 20 * i;
  svg += `\n<line x1="${width - right + 12}" y1="${y}" x2="${width - right + 36}" y2="${y}" stroke="${colour}" stroke-width="2"/>`;
  svg += `<text x="${width - right + 42}" y="${y + 4}">${name} (slope ${slope(points).toFixed(2)})</text>\n`;
});
svg += '</svg>\n';
writeFileSync(output, svg);
