// Opens a volskin preview page (index.html, from disk) in headless Chromium through puppeteer-core,
// waits until the page has played every clip and published its measurements as JSON in
// <pre id="status">, takes a screenshot and prints one line of JSON:
//   {"status": {page's JSON}, "consoleErrors": [...], "consoleWarnings": [...], "seconds": S,
//    "screenshot": {"file", "width", "height", "variance", "left", "right"}}
// where left/right are the fractions of the 3D view's left and right halves that differ from its
// background and variance is the luminance variance of the view (0–255 scale).
// Usage: node preview_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash '#clip=…&paused']
//                               [--timeout SECONDS] [--size WIDTHxHEIGHT]
// Chromium: $VOLSKIN_CHROMIUM, else /usr/bin/chromium. puppeteer-core: through the usual module
// lookup, else <project>/.deps/browser/node_modules (scripts/install-deps.sh puts it there).
// Exit code: 0 when the page was checked (whatever it found), 2 on usage or browser failures,
// 3 when puppeteer-core or Chromium cannot be found.
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { mkdtemp, rm } from 'node:fs/promises';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

function loadPuppeteer() {
  const require = createRequire(import.meta.url);
  for (const name of ['puppeteer-core',
                      path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../../.deps/browser/node_modules/puppeteer-core')]) {
    try {
      return require(name);
    } catch {
      // next candidate
    }
  }
  return null;
}

const args = process.argv.slice(2);
const option = (name, fallback) => {
  const i = args.indexOf(name);
  if (i < 0) return fallback;
  const value = args[i + 1];
  args.splice(i, 2);
  return value;
};
const screenshotFile = option('--screenshot', null);
const hash = option('--hash', '');
const timeout = Number(option('--timeout', '240')) * 1000;
const [width, height] = option('--size', '1400x820').split('x').map(Number);
const page_file = args[0];
if (!page_file || !existsSync(page_file) || !(width > 0 && height > 0)) {
  console.log('usage: node preview_check.mjs INDEX_HTML [--screenshot FILE.png] [--hash H] [--timeout S] [--size WxH]');
  process.exit(2);
}
const puppeteer = loadPuppeteer();
if (!puppeteer) {
  console.log('puppeteer-core not found (run scripts/install-deps.sh)');
  process.exit(3);
}
const chromium = process.env.VOLSKIN_CHROMIUM || '/usr/bin/chromium';
if (!existsSync(chromium)) {
  console.log(`Chromium not found at ${chromium} (run scripts/install-deps.sh, or set VOLSKIN_CHROMIUM)`);
  process.exit(3);
}

const profile = await mkdtemp(path.join(os.tmpdir(), 'volskin-chromium-'));
let browser = null;
try {
  browser = await puppeteer.launch({
    executablePath: chromium,
    headless: true,
    userDataDir: profile,
    args: ['--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run', '--disable-background-networking',
           '--disable-component-update', '--disable-sync', '--enable-unsafe-swiftshader', '--hide-scrollbars'],
    defaultViewport: {width, height, deviceScaleFactor: 1},
  });
  const page = await browser.newPage();
  const consoleErrors = [], consoleWarnings = [];
  page.on('console', (message) => {
    const text = message.text();
    if (message.type() === 'error') consoleErrors.push(text);
    else if (message.type() === 'warn' || message.type() === 'warning') consoleWarnings.push(text);
  });
  page.on('pageerror', (error) => consoleErrors.push(`uncaught: ${error.message}`));
  page.on('requestfailed', (request) => consoleErrors.push(`failed to load ${request.url()}: ${request.failure()?.errorText}`));
  const started = Date.now();
  await page.goto(pathToFileURL(path.resolve(page_file)).href + hash, {waitUntil: 'load'});
  await page.waitForFunction(() => {
    try {
      const status = JSON.parse(document.getElementById('status').textContent);
      return 'clips' in status || 'error' in status;
    } catch {
      return false;
    }
  }, {timeout, polling: 250});
  const seconds = (Date.now() - started) / 1000;
  const status = JSON.parse(await page.$eval('#status', (e) => e.textContent));
  // Let the page apply the address's state and draw it.
  await page.evaluate(() => new Promise((resolve) => requestAnimationFrame(() => requestAnimationFrame(() => setTimeout(resolve, 100)))));
  const result = {status, consoleErrors, consoleWarnings, seconds};
  const png = await page.screenshot({type: 'png', ...(screenshotFile ? {path: screenshotFile} : {})});
  const view = await page.$eval('#view', (e) => {
    const r = e.getBoundingClientRect();
    return {x: r.left, y: r.top, width: r.width, height: r.height};
  });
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
} catch (error) {
  console.log(`preview check failed: ${error && error.message ? error.message : error}`);
  process.exitCode = 2;
} finally {
  if (browser) await browser.close();
  await rm(profile, {recursive: true, force: true});
}
