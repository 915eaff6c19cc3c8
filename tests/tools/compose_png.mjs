// Puts parts of PNG pictures side by side into one PNG, each with a caption (headless Chromium's
// canvas does the decoding, scaling and encoding).
// Usage: node compose_png.mjs OUT.png --size WIDTHxHEIGHT PANEL [PANEL …]
//   PANEL = FILE.png@LEFT,RIGHT=CAPTION: the horizontal band [LEFT, RIGHT) of FILE as fractions of
//   its width (0,1 for all of it), scaled to fit its share of OUT's width (equal shares).
// Exit 0 on success, 2 on usage or browser failures, 3 when puppeteer-core or Chromium are missing.
import { existsSync, readFileSync, writeFileSync } from 'node:fs';
import { withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const sizeAt = args.indexOf('--size');
const [width, height] = (sizeAt >= 0 ? args.splice(sizeAt, 2)[1] : '1200x600').split('x').map(Number);
const [output, ...specs] = args;
const panels = specs.map((spec) => {
  const m = /^(.+\.png)@([0-9.]+),([0-9.]+)=(.*)$/.exec(spec);
  return m && existsSync(m[1]) ? {file: m[1], left: Number(m[2]), right: Number(m[3]), caption: m[4]} : null;
});
if (!output || !panels.length || panels.some((p) => !p || !(p.right > p.left)) || !(width > 0 && height > 0)) {
  console.log('usage: node compose_png.mjs OUT.png --size WxH FILE.png@LEFT,RIGHT=CAPTION …');
  process.exit(2);
}
await withBrowser('compose', {}, async (browser) => {
  const page = await browser.newPage();
  const inputs = panels.map((p) => ({...p, data: readFileSync(p.file).toString('base64')}));
  const base64 = await page.evaluate(async (inputs, width, height) => {
    const canvas = new OffscreenCanvas(width, height);
    const g = canvas.getContext('2d');
    g.fillStyle = '#3a4048';
    g.fillRect(0, 0, width, height);
    const cell = width / inputs.length;
    for (let i = 0; i < inputs.length; ++i) {
      const p = inputs[i];
      const bytes = Uint8Array.from(atob(p.data), (c) => c.charCodeAt(0));
      const bitmap = await createImageBitmap(new Blob([bytes], {type: 'image/png'}));
      const sx = p.left * bitmap.width, sw = (p.right - p.left) * bitmap.width;
      const scale = Math.min(cell / sw, height / bitmap.height);
      const dw = sw * scale, dh = bitmap.height * scale;
      g.drawImage(bitmap, sx, 0, sw, bitmap.height, i * cell + (cell - dw) / 2, (height - dh) / 2, dw, dh);
      g.font = '600 17px "DejaVu Sans", sans-serif';
      g.fillStyle = '#d8dde3';
      g.textAlign = 'center';
      g.fillText(p.caption, i * cell + cell / 2, 26);
      if (i > 0) {
        g.fillStyle = '#262b31';
        g.fillRect(i * cell - 1, 0, 2, height);
      }
    }
    const blob = await canvas.convertToBlob({type: 'image/png'});
    const buffer = new Uint8Array(await blob.arrayBuffer());
    let text = '';
    for (let i = 0; i < buffer.length; i += 0x8000) text += String.fromCharCode(...buffer.subarray(i, i + 0x8000));
    return btoa(text);
  }, inputs, width, height);
  writeFileSync(output, Buffer.from(base64, 'base64'));
  console.log(`wrote ${output}`);
});
