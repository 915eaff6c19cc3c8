// Opens a volskin preview page (index.html, from disk) in headless Chromium through puppeteer-core
// with the zone frames of shape control drawn (the address should hold #frames=1), and prints one
// line of JSON:
//   {"status": {page's JSON}, "consoleErrors": [...], "frames": [zone frames as drawn on the corrected
//    model: region, preset, shares, joint, origin, axes, jointWorld, drawn], "toggle": true|false,
//    "differing": fraction of the 3D view's pixels that change when the frames are switched off,
//    "screenshot": FILE.png (with the frames) when asked}
// Usage: node frames_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash '#frames=1&…']
//                              [--timeout SECONDS] [--size WIDTHxHEIGHT] [--view-only]
// Exit code: 0 when the page was checked (whatever it found), 2 on usage or browser failures,
// 3 when puppeteer-core or Chromium cannot be found.
import { openPreview, pageOptions, withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const options = pageOptions(args, 'usage: node frames_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash H] [--timeout S] [--size WxH] [--view-only]');
const {screenshotFile, width, height} = options;
await withBrowser('frames check', {width, height}, async (browser) => {
  const {page, status, consoleErrors} = await openPreview(browser, options);
  const settle = () => page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(resolve, 100)))));
  await settle();
  const view = await page.$eval('#view', (e) => {
    const r = e.getBoundingClientRect();
    return {x: r.left, y: r.top, width: r.width, height: r.height};
  });
  const frames = await page.evaluate(() => window.volskinPreview.zoneFrames());
  const toggle = await page.evaluate(() => !!document.getElementById('frames'));
  const on = await page.screenshot({type: 'png', clip: view, ...(screenshotFile ? {path: screenshotFile} : {})});
  await page.evaluate(() => window.volskinPreview.setFrames(false));
  await settle();
  const off = await page.screenshot({type: 'png', clip: view});
  const differing = await page.evaluate(async (a, b) => {
    const pixels = async (base64) => {
      const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
      const bitmap = await createImageBitmap(new Blob([bytes], {type: 'image/png'}));
      const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
      const g = canvas.getContext('2d');
      g.drawImage(bitmap, 0, 0);
      return g.getImageData(0, 0, bitmap.width, bitmap.height).data;
    };
    const [p, q] = [await pixels(a), await pixels(b)];
    let count = 0;
    for (let i = 0; i < p.length; i += 4)
      if (Math.max(Math.abs(p[i] - q[i]), Math.abs(p[i + 1] - q[i + 1]), Math.abs(p[i + 2] - q[i + 2])) > 24) ++count;
    return count / (p.length / 4);
  }, Buffer.from(on).toString('base64'), Buffer.from(off).toString('base64'));
  const result = {status, consoleErrors, frames, toggle, differing};
  if (screenshotFile) result.screenshot = screenshotFile;
  console.log(JSON.stringify(result));
});
