// Opens a volskin preview page (index.html, from disk) in headless Chromium through puppeteer-core,
// waits until the page has played every clip and published its measurements as JSON in
// <pre id="status">, takes a screenshot and prints one line of JSON:
//   {"status": {page's JSON}, "consoleErrors": [...], "consoleWarnings": [...], "seconds": S,
//    "screenshot": {"file", "width", "height", "variance", "left", "right"}}
// where left/right are the fractions of the 3D view's left and right halves that differ from its
// background and variance is the luminance variance of the view (0–255 scale).
// Usage: node preview_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash '#clip=…&paused']
//                               [--timeout SECONDS] [--size WIDTHxHEIGHT] [--view-only]
// --view-only: the screenshot holds the 3D view alone (the pictures of README.md and docs/), not the whole page.
// Chromium: $VOLSKIN_CHROMIUM, else /usr/bin/chromium. puppeteer-core: through the usual module
// lookup, else <project>/.deps/browser/node_modules (scripts/install-deps.sh puts it there).
// Exit code: 0 when the page was checked (whatever it found), 2 on usage or browser failures,
// 3 when puppeteer-core or Chromium cannot be found.
import { openPreview, pageOptions, withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const options = pageOptions(args, 'usage: node preview_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash H] [--timeout S] [--size WxH] [--view-only]');
const {screenshotFile, viewOnly, width, height} = options;
await withBrowser('preview check', {width, height}, async (browser) => {
  const {page, status, consoleErrors, consoleWarnings, seconds} = await openPreview(browser, options, {failedRequests: true});
  // Let the page apply the address's state and draw it.
  await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(resolve, 100)))));
  const result = {status, consoleErrors, consoleWarnings, seconds};
  const view = await page.$eval('#view', (e) => {
    const r = e.getBoundingClientRect();
    return {x: r.left, y: r.top, width: r.width, height: r.height};
  });
  const png = await page.screenshot({type: 'png', ...(screenshotFile ? {path: screenshotFile} : {}),
                                     ...(viewOnly ? {clip: view} : {})});
  if (viewOnly) view.x = view.y = 0;
  result.screenshot = await page.evaluate(async (base64, view) => {
    const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
    const bitmap = await createImageBitmap(new Blob([bytes], {type: 'image/png'}));
    const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = canvas.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const x0 = Math.round(view.x), y0 = Math.round(view.y);
    const w = Math.round(view.width), h = Math.round(view.height);
    const pixels = g.getImageData(x0, y0, w, h).data;
    const background = [pixels[0], pixels[1], pixels[2]];
    let sum = 0, sum2 = 0, left = 0, right = 0;
    for (let y = 0; y < h; ++y)
      for (let x = 0; x < w; ++x) {
        const i = 4 * (y * w + x);
        const luminance = 0.2126 * pixels[i] + 0.7152 * pixels[i + 1] + 0.0722 * pixels[i + 2];
        sum += luminance;
        sum2 += luminance * luminance;
        const differs = Math.max(Math.abs(pixels[i] - background[0]), Math.abs(pixels[i + 1] - background[1]),
                                 Math.abs(pixels[i + 2] - background[2])) > 24;
        if (differs && x < w / 2) ++left;
        if (differs && x >= w / 2) ++right;
      }
    const n = w * h;
    return {width: bitmap.width, height: bitmap.height, variance: sum2 / n - (sum / n) ** 2,
            left: left / (n / 2), right: right / (n / 2)};
  }, Buffer.from(png).toString('base64'), view);
  if (screenshotFile) result.screenshot.file = screenshotFile;
  console.log(JSON.stringify(result));
});
