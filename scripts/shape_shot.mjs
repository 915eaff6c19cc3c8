// One copy of a volskin preview page (plain LBS or corrected) seen from a fixed camera, so that bakes
// of the same creature with different settings (the shape presets of docs/shape.md) are drawn from
// the same place: the camera looks at a point of the creature's own space (a bone's head, or the
// centre of the LBS copy's bounding box) from a direction and distance given on the command line.
// Usage: node scripts/shape_shot.mjs INDEX_HTML --screenshot FILE.png [--hash '#clip=…&frame=…&paused']
//          [--size WxH] [--copy lbs|corrected] [--bone NAME] [--from X,Y,Z] [--distance D]
// --from: the direction from the point to the camera (default 0,0.3,1); --distance: in units of
// the LBS copy's bounding-box diagonal at that frame (default 1.1). Prints one line of JSON:
// {"at": [x, y, z], "distance": D, "screenshot": FILE}. Exit 0 on success, 2 on usage or browser
// failures, 3 when puppeteer-core or Chromium cannot be found (tests/tools/browser.mjs).
import { openPreview, optionTaker, pageOptions, withBrowser } from '../tests/tools/browser.mjs';

const args = process.argv.slice(2);
const option = optionTaker(args);
const copy = option('--copy', 'corrected');
const bone = option('--bone', null);
const from = option('--from', '0,0.3,1').split(',').map(Number);
const distance = Number(option('--distance', '1.1'));
const usage = 'usage: node scripts/shape_shot.mjs INDEX_HTML --screenshot FILE.png [--hash H] [--size WxH] ' +
              '[--copy lbs|corrected] [--bone NAME] [--from X,Y,Z] [--distance D]';
const options = pageOptions(args, usage);
if (!options.screenshotFile || !['lbs', 'corrected'].includes(copy) || from.length !== 3 || from.some((v) => !Number.isFinite(v)) ||
    !(distance > 0)) {
  console.log(usage);
  process.exit(2);
}

await withBrowser('shape shot', {width: options.width, height: options.height}, async (browser) => {
  const {page, status} = await openPreview(browser, options);
  if (status.error) throw new Error(status.error);
  const at = await page.evaluate((copy, bone, from, distance) => {
    const {THREE, camera, controls, sun, models, setPlaying, state, requestRender} = window.volskinPreview;
    setPlaying(false);
    state.userMoved = true;  // the page no longer frames the creature itself
    const shown = models[copy], other = models[copy === 'lbs' ? 'corrected' : 'lbs'];
    other.holder.visible = false;
    for (const m of [shown, other]) m.holder.updateMatrixWorld(true);
    const box = new THREE.Box3().setFromObject(models.lbs.gltf.scene, true);
    const point = new THREE.Vector3();
    if (bone) {
      const object = shown.gltf.scene.getObjectByName(bone);
      if (!object) throw new Error(`no node named '${bone}'`);
      object.getWorldPosition(point).sub(shown.holder.position);
    } else {
      box.getCenter(point).sub(models.lbs.holder.position);
    }
    const target = point.clone().add(shown.holder.position);
    const away = box.getSize(new THREE.Vector3()).length() * distance;
    camera.position.copy(target).addScaledVector(new THREE.Vector3(...from).normalize(), away);
    camera.near = away / 100;
    camera.far = away * 100;
    camera.updateProjectionMatrix();
    camera.lookAt(target);
    sun.position.copy(camera.position).add(new THREE.Vector3(0, away, 0));
    if (controls) {
      controls.target.copy(target);
      controls.update();
    }
    requestRender();
    return {point: point.toArray(), away};
  }, copy, bone, from, distance);
  await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(resolve, 100)))));
  const view = await page.$eval('#view', (e) => {
    const r = e.getBoundingClientRect();
    return {x: r.left, y: r.top, width: r.width, height: r.height};
  });
  await page.screenshot({type: 'png', path: options.screenshotFile, clip: view});
  console.log(JSON.stringify({at: at.point, distance: at.away, screenshot: options.screenshotFile}));
});
