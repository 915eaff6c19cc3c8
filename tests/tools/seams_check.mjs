// Opens a volskin preview page (index.html, from disk) in headless Chromium through puppeteer-core,
// waits until the page has measured every baked frame, then, with the page's own three.js, poses the
// corrected glTF at every baked frame (AnimationMixer, morph weights as animated) and reads back
// what three.js draws on the CPU: SkinnedMesh.getVertexPosition (morph targets, then
// applyBoneTransform) of every render vertex of every primitive of every part. Per frame it prints
//   rendered  volume of the *render* triangles (the primitives' index buffers, seams as drawn)
//   welded    volume of the welded surface as drawn (the page's volume triangles, one copy per welded vertex)
//   reported  the corrected volume the bake reported for the frame (report.json, double precision)
//   gap       largest distance between render copies of one rest position (same primitive set)
//   area, diagonal  of the drawn render surface (world units)
// as one line of JSON: {"status": {page}, "consoleErrors": [...], "frames": [...], "screenshot": FILE?}.
// Usage: node seams_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash '#clip=…&frame=…'] [--size WxH]
//                            [--view-only] [--timeout SECONDS]
// The screenshot is taken after the measurements, of the page as the address left it (--view-only:
// the 3D view alone).
// Exit code: 0 when the page was measured, 2 on usage or browser failures, 3 when puppeteer-core or
// Chromium cannot be found (browser.mjs).
import { existsSync } from 'node:fs';
import path from 'node:path';
import { pathToFileURL } from 'node:url';
import { optionTaker, withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const option = optionTaker(args);
const screenshotFile = option('--screenshot', null);
const hash = option('--hash', '');
const timeout = Number(option('--timeout', '240')) * 1000;
const [width, height] = option('--size', '1400x820').split('x').map(Number);
const viewOnlyAt = args.indexOf('--view-only');
const viewOnly = viewOnlyAt >= 0;
if (viewOnly) args.splice(viewOnlyAt, 1);
const pageFile = args[0];
if (!pageFile || !existsSync(pageFile) || !(width > 0 && height > 0)) {
  console.log('usage: node seams_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash H] [--size WxH] [--view-only] [--timeout S]');
  process.exit(2);
}

await withBrowser('seams check', {width, height}, async (browser) => {
  const page = await browser.newPage();
  const consoleErrors = [];
  page.on('console', (message) => { if (message.type() === 'error') consoleErrors.push(message.text()); });
  page.on('pageerror', (error) => consoleErrors.push(`uncaught: ${error.message}`));
  await page.goto(pathToFileURL(path.resolve(pageFile)).href + hash, {waitUntil: 'load'});
  await page.waitForFunction(() => {
    try {
      const status = JSON.parse(document.getElementById('status').textContent);
      return 'clips' in status || 'error' in status;
    } catch {
      return false;
    }
  }, {timeout, polling: 250});
  const status = JSON.parse(await page.$eval('#status', (e) => e.textContent));
  const result = {status, consoleErrors, frames: []};
  if (!('error' in status)) {
    result.frames = await page.evaluate(() => {
      const preview = window.volskinPreview;
      if (!preview || !preview.probe) throw new Error('the page does not expose window.volskinPreview.probe');
      const {THREE, probe, data} = preview;
      const model = probe.corrected;
      const v = new THREE.Vector3();
      const frames = [];
      for (let c = 0; c < data.clips.length; ++c) {
        const clip = data.clips[c];
        for (let f = 0; f < clip.times.length; ++f) {
          model.pose(c, clip.times[f]);
          const welded = model.volume();  // fills part.points with the welded vertices as drawn
          let rendered = 0, area = 0, gap = 0;
          const box = new THREE.Box3();
          for (const part of model.parts) {
            // The same origin as the welded sum (the mean of the welded vertices): a cracked surface's
            // volume depends on it, a closed one's does not.
            let cx = 0, cy = 0, cz = 0;
            const n = Math.max(part.used.length, 1);
            for (let i = 0; i < part.points.length; i += 3) { cx += part.points[i]; cy += part.points[i + 1]; cz += part.points[i + 2]; }
            cx /= n; cy /= n; cz /= n;
            const copies = new Map();  // rest position (float32 bits as written) → first drawn copy
            for (const m of part.meshes) {
              const object = m.object, geometry = object.geometry, rest = geometry.attributes.position;
              const drawn = new Float64Array(3 * rest.count);
              for (let i = 0; i < rest.count; ++i) {
                object.getVertexPosition(i, v).applyMatrix4(object.matrixWorld).sub(model.holder.position);
                drawn[3 * i] = v.x - cx; drawn[3 * i + 1] = v.y - cy; drawn[3 * i + 2] = v.z - cz;
                box.expandByPoint(v);
                const key = `${rest.getX(i)},${rest.getY(i)},${rest.getZ(i)}`;
                const first = copies.get(key);
                if (first) gap = Math.max(gap, Math.hypot(drawn[3 * i] - first[0], drawn[3 * i + 1] - first[1], drawn[3 * i + 2] - first[2]));
                else copies.set(key, [drawn[3 * i], drawn[3 * i + 1], drawn[3 * i + 2]]);
              }
              const index = geometry.index ? geometry.index.array : Uint32Array.from({length: rest.count}, (_, i) => i);
              for (let t = 0; t + 2 < index.length; t += 3) {
                const a = 3 * index[t], b = 3 * index[t + 1], q = 3 * index[t + 2];
                const ax = drawn[a], ay = drawn[a + 1], az = drawn[a + 2];
                const bx = drawn[b], by = drawn[b + 1], bz = drawn[b + 2];
                const qx = drawn[q], qy = drawn[q + 1], qz = drawn[q + 2];
                rendered += (ax * (by * qz - bz * qy) + ay * (bz * qx - bx * qz) + az * (bx * qy - by * qx)) / 6;
                const ux = bx - ax, uy = by - ay, uz = bz - az, wx = qx - ax, wy = qy - ay, wz = qz - az;
                area += 0.5 * Math.hypot(uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx);
              }
            }
          }
          frames.push({clip: c, frame: f, time: clip.times[f], rendered, welded, reported: clip.corrected[f],
                       rest: clip.rest[f], gap, area, diagonal: box.isEmpty() ? 0 : box.max.distanceTo(box.min)});
        }
      }
      return frames;
    });
  }
  if (screenshotFile) {
    // Back to the state the address asked for (the measurements posed the probe copies only).
    await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(resolve, 100)))));
    const view = await page.$eval('#view', (e) => {
      const r = e.getBoundingClientRect();
      return {x: r.left, y: r.top, width: r.width, height: r.height};
    });
    await page.screenshot({type: 'png', path: screenshotFile, ...(viewOnly ? {clip: view} : {})});
    result.screenshot = screenshotFile;
  }
  console.log(JSON.stringify(result));
});
