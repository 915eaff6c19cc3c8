// Headless Chromium through puppeteer-core, and command-line options, for the tools in this folder.
// Chromium: $VOLSKIN_CHROMIUM, else /usr/bin/chromium. puppeteer-core: through the usual module
// lookup, else <project>/.deps/browser/node_modules (scripts/install-deps.sh puts it there).
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { mkdtemp, rm } from 'node:fs/promises';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath, pathToFileURL } from 'node:url';

export const projectDir = path.resolve(path.dirname(fileURLToPath(import.meta.url)), '../..');

/// `option(name, fallback)`: removes `name VALUE` from args and returns VALUE (else fallback).
export function optionTaker(args) {
  return (name, fallback) => {
    const i = args.indexOf(name);
    if (i < 0) return fallback;
    const value = args[i + 1];
    args.splice(i, 2);
    return value;
  };
}

/// The options of a tool that opens a preview page, taken from `args` once the tool has taken its
/// own: INDEX_HTML [--screenshot FILE.png] [--hash H] [--timeout SECONDS] [--size WxH] [--view-only].
/// Prints `usage` and exits 2 when the page does not exist or the size is not WxH.
export function pageOptions(args, usage) {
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
    console.log(usage);
    process.exit(2);
  }
  return {pageFile, screenshotFile, hash, timeout, width, height, viewOnly};
}

/// Opens the preview page `pageFile` (with `hash`) in a new tab of `browser` and waits until it has
/// published its JSON status in <pre id="status"> (its clips' measurements, or an error).
/// Returns {page, status, consoleErrors, consoleWarnings, seconds}: console errors and uncaught
/// exceptions (and, with `failedRequests`, files that failed to load), warnings, and how long the
/// page took.
export async function openPreview(browser, {pageFile, hash, timeout}, {failedRequests = false} = {}) {
  const page = await browser.newPage();
  const consoleErrors = [], consoleWarnings = [];
  page.on('console', (message) => {
    const text = message.text();
    if (message.type() === 'error') consoleErrors.push(text);
    else if (message.type() === 'warn' || message.type() === 'warning') consoleWarnings.push(text);
  });
  page.on('pageerror', (error) => consoleErrors.push(`uncaught: ${error.message}`));
  if (failedRequests)
    page.on('requestfailed', (request) => consoleErrors.push(`failed to load ${request.url()}: ${request.failure()?.errorText}`));
  const started = Date.now();
  await page.goto(pathToFileURL(path.resolve(pageFile)).href + hash, {waitUntil: 'load'});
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
  return {page, status, consoleErrors, consoleWarnings, seconds};
}

function loadPuppeteer() {
  const require = createRequire(import.meta.url);
  for (const name of ['puppeteer-core', path.join(projectDir, '.deps/browser/node_modules/puppeteer-core')]) {
    try {
      return require(name);
    } catch {
      // next candidate
    }
  }
  return null;
}

/// Runs `work(browser)` in a fresh headless Chromium (its own throw-away profile) and closes it.
/// Prints one line and exits 3 when puppeteer-core or Chromium is missing; prints
/// "<what> failed: <message>" and sets exit code 2 when `work` throws.
export async function withBrowser(what, {width = 1400, height = 820} = {}, work) {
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
    await work(browser);
  } catch (error) {
    console.log(`${what} failed: ${error && error.message ? error.message : error}`);
    process.exitCode = 2;
  } finally {
    if (browser) await browser.close();
    await rm(profile, {recursive: true, force: true});
  }
}
