// Opens a volskin preview page (index.html, from disk) in headless Chromium through puppeteer-core,
// waits until the page has measured every baked frame, then, with the page's own three.js, poses the
// corrected glTF at every baked frame (AnimationMixer, morph weights as animated) and reads back
// what three.js draws on the CPU: SkinnedMesh.getVertexPosition (morph targets, then
// applyBoneTransform) of every render vertex of every primitive of every part. Per frame it prints
//   rendered  volume of the *render* triangles (the primitives' index buffers, seams as drawn) of
//             the corrected components: those whose welded triangle is one of the page's volume triangles
//   renderedAll  the same over every render triangle (open parts included: origin-dependent)
//   welded    volume of the welded surface as drawn (the page's volume triangles, one copy per welded vertex)
//   reported  the corrected volume the bake reported for the frame (report.json, double precision)
//   gap, gapAt  largest distance between render copies of one rest position (same part), and where
//             (a copy as drawn, world units, relative to the page's model holder)
//   area, diagonal  of the drawn render surface (world units)
// as one line of JSON: {"status": {page}, "consoleErrors": [...], "frames": [...], "screenshot": FILE?}.
// Usage: node seams_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash '#clip=…&frame=…'] [--size WxH]
//                            [--view-only] [--zoom FRACTION [--zoom-on JSON]] [--timeout SECONDS]
// The screenshot is taken after the measurements, of the page as the address left it (--view-only:
// the 3D view alone); --zoom: at the frame of the largest seam gap instead, the camera FRACTION × the
// diagonal away from that gap on the corrected copy, looking at it from outside the body (printed as
// "zoomedOn"; --zoom-on takes such a "zoomedOn" of another run, to look at the same place).
// Exit code: 0 when the page was measured, 2 on usage or browser failures, 3 when puppeteer-core or
// Chromium cannot be found (browser.mjs).
import { openPreview, optionTaker, pageOptions, withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const option = optionTaker(args);
const zoom = Number(option('--zoom', '0'));
const zoomOn = JSON.parse(option('--zoom-on', 'null'));
const zoomFrom = option('--zoom-from', 'outside');
const options = pageOptions(args, 'usage: node seams_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash H] [--size WxH] [--view-only] [--timeout S]');
const {screenshotFile, viewOnly, width, height} = options;

await withBrowser('seams check', {width, height}, async (browser) => {
  const {page, status, consoleErrors} = await openPreview(browser, options);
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
          let rendered = 0, renderedAll = 0, matched = 0, volumeTriangles = 0, area = 0, gap = 0, gapAt = null;
          const box = new THREE.Box3(), centre = new THREE.Vector3();
          for (const part of model.parts) {
            // The same origin as the welded sum (the mean of the welded vertices): a cracked surface's
            // volume depends on it, a closed one's does not.
            let cx = 0, cy = 0, cz = 0;
            const n = Math.max(part.used.length, 1);
            for (let i = 0; i < part.points.length; i += 3) { cx += part.points[i]; cy += part.points[i + 1]; cz += part.points[i + 2]; }
            cx /= n; cy /= n; cz /= n;
            const copies = new Map();  // rest position (float32 bits as written) → first drawn copy used by a triangle
            // The welded vertex of a render vertex is its first copy (volskin's representative), so a
            // render triangle lies on the corrected surface when its triple of first copies is a volume triangle.
            const key3 = (a, b, c) => (a < b && a < c ? `${a},${b},${c}` : b < c ? `${b},${c},${a}` : `${c},${a},${b}`);
            const surface = new Set();
            for (let t = 0; t < part.data.triangles.length; t += 3)
              surface.add(key3(part.data.triangles[t], part.data.triangles[t + 1], part.data.triangles[t + 2]));
            volumeTriangles += surface.size;
            const firstCopy = new Map();
            for (const m of part.meshes) {
              const object = m.object, geometry = object.geometry, rest = geometry.attributes.position;
              const drawn = new Float64Array(3 * rest.count);
              const representative = new Int32Array(rest.count);
              const index = geometry.index ? geometry.index.array : Uint32Array.from({length: rest.count}, (_, i) => i);
              const used = new Uint8Array(rest.count);
              for (const i of index) used[i] = 1;
              for (let i = 0; i < rest.count; ++i) {
                object.getVertexPosition(i, v).applyMatrix4(object.matrixWorld).sub(model.holder.position);
                drawn[3 * i] = v.x - cx; drawn[3 * i + 1] = v.y - cy; drawn[3 * i + 2] = v.z - cz;
                box.expandByPoint(v);
                const key = `${rest.getX(i)},${rest.getY(i)},${rest.getZ(i)}`;
                if (!firstCopy.has(key)) firstCopy.set(key, m.first + i);
                representative[i] = firstCopy.get(key);
                if (!used[i]) continue;  // a copy no triangle draws opens no crack
                const first = copies.get(key);
                if (!first) {
                  copies.set(key, [drawn[3 * i], drawn[3 * i + 1], drawn[3 * i + 2]]);
                  continue;
                }
                const apart = Math.hypot(drawn[3 * i] - first[0], drawn[3 * i + 1] - first[1], drawn[3 * i + 2] - first[2]);
                if (apart > gap) {
                  gap = apart;
                  gapAt = [v.x, v.y, v.z];
                }
              }
              for (let t = 0; t + 2 < index.length; t += 3) {
                const a = 3 * index[t], b = 3 * index[t + 1], q = 3 * index[t + 2];
                const ax = drawn[a], ay = drawn[a + 1], az = drawn[a + 2];
                const bx = drawn[b], by = drawn[b + 1], bz = drawn[b + 2];
                const qx = drawn[q], qy = drawn[q + 1], qz = drawn[q + 2];
                const det = (ax * (by * qz - bz * qy) + ay * (bz * qx - bx * qz) + az * (bx * qy - by * qx)) / 6;
                renderedAll += det;
                if (surface.has(key3(representative[index[t]], representative[index[t + 1]], representative[index[t + 2]]))) {
                  rendered += det;
                  ++matched;
                }
                const ux = bx - ax, uy = by - ay, uz = bz - az, wx = qx - ax, wy = qy - ay, wz = qz - az;
                area += 0.5 * Math.hypot(uy * wz - uz * wy, uz * wx - ux * wz, ux * wy - uy * wx);
              }
            }
          }
          frames.push({clip: c, frame: f, time: clip.times[f], rendered, renderedAll, matched, volumeTriangles, welded, reported: clip.corrected[f],
                       rest: clip.rest[f], gap, gapAt, area, diagonal: box.isEmpty() ? 0 : box.max.distanceTo(box.min),
                       centre: box.isEmpty() ? null : box.getCenter(centre).toArray()});
        }
      }
      return frames;
    });
  }
  const worst = zoomOn || result.frames.reduce((w, f) => (f.gap > (w ? w.gap : 0) ? f : w), null);
  if (zoom > 0 && worst) {
    result.zoomedOn = {clip: worst.clip, frame: worst.frame, gap: worst.gap, gapAt: worst.gapAt, centre: worst.centre,
                       diagonal: worst.diagonal};
    await page.evaluate((worst, zoom, process_from) => {
      const {THREE, camera, controls, sun, models, setClip, setFrame, setPlaying, state, requestRender} = window.volskinPreview;
      setPlaying(false);
      state.userMoved = true;  // the page no longer frames the whole creature
      setClip(worst.clip);
      setFrame(worst.frame);
      const target = new THREE.Vector3(...worst.gapAt).add(models.corrected.holder.position);
      const out = process_from === "page" && controls ? camera.position.clone().sub(controls.target).normalize()
        : new THREE.Vector3(...worst.gapAt).sub(new THREE.Vector3(...worst.centre)).normalize();
      const distance = zoom * worst.diagonal;
      camera.position.copy(target).addScaledVector(out, distance);
      camera.near = distance / 100;
      camera.far = distance * 100;
      camera.updateProjectionMatrix();
      camera.lookAt(target);
      sun.position.copy(camera.position).add(new THREE.Vector3(0, distance, 0));  // lit from the camera, as the page does
      if (controls) {
        controls.target.copy(target);
        controls.update();
      }
      requestRender();
    }, worst, zoom, zoomFrom);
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
