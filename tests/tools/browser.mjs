// Headless Chromium through puppeteer-core, and command-line options, for the tools in this folder.
// Chromium: $VOLSKIN_CHROMIUM, else /usr/bin/chromium. puppeteer-core: through the usual module
// lookup, else <project>/.deps/browser/node_modules (scripts/install-deps.sh puts it there).
import { createRequire } from 'node:module';
import { existsSync } from 'node:fs';
import { mkdtemp, rm } from 'node:fs/promises';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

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
