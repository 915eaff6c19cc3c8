// Renders the PLY that `volskin segment --pieces` writes (closed region pieces: mesh faces in the
// region's colour, caps lighter) with three.js in headless Chromium and saves a PNG; prints one
// line of JSON: {"regions": [{name, volume, faces, caps}], "screenshot": {file, width, height, covered}}
// where covered is the fraction of the picture that differs from the background.
// Usage: node render_pieces.mjs PIECES.ply --screenshot FILE.png [--size WIDTHxHEIGHT]
//                               [--azimuth DEG] [--elevation DEG] [--up y|z]
// --up z: the file's +z is drawn upwards (meshes modelled Z-up, as the Quaternius animals' bind space).
// three.js: $VOLSKIN_THREE, else <project>/.deps/three/node_modules/three (scripts/install-deps.sh).
// Chromium and puppeteer-core as for preview_check.mjs. Exit 0 on success, 2 on usage, file or
// browser failures, 3 when puppeteer-core, Chromium or three.js cannot be found.
import { existsSync, readFileSync } from 'node:fs';
import path from 'node:path';
import { optionTaker, projectDir, withBrowser } from './browser.mjs';

const args = process.argv.slice(2);
const option = optionTaker(args);
const screenshotFile = option('--screenshot', null);
const [width, height] = option('--size', '1200x600').split('x').map(Number);
const azimuth = Number(option('--azimuth', '-30'));
const elevation = Number(option('--elevation', '18'));
const up = option('--up', 'y');
const plyFile = args[0];
if (!plyFile || !existsSync(plyFile) || !screenshotFile || !(width > 0 && height > 0) || !['y', 'z'].includes(up)) {
  console.log('usage: node render_pieces.mjs PIECES.ply --screenshot FILE.png [--size WxH] [--azimuth DEG] [--elevation DEG] [--up y|z]');
  process.exit(2);
}

/// Parses the binary little-endian PLY of `segment --pieces` into flat, non-indexed triangles.
function readPieces(file) {
  const bytes = readFileSync(file);
  const end = bytes.indexOf('end_header\n');
  if (end < 0) throw new Error(`${file}: not a PLY file`);
  const header = bytes.subarray(0, end).toString('latin1').split('\n');
  if (!header.includes('format binary_little_endian 1.0')) throw new Error(`${file}: not binary little-endian PLY`);
  const count = (element) => Number((header.find((l) => l.startsWith(`element ${element} `)) || '').split(' ')[2]);
  const vertices = count('vertex'), faces = count('face');
  const names = [];
  for (const line of header) {
    const m = /^comment region (\d+) (.*) volume (\S+)$/.exec(line);
    if (m) names[Number(m[1])] = {name: m[2], volume: Number(m[3]), faces: 0, caps: 0};
  }
  const view = new DataView(bytes.buffer, bytes.byteOffset + end + 'end_header\n'.length);
  if (view.byteLength !== vertices * 27 + faces * 18) throw new Error(`${file}: unexpected size (not written by volskin segment --pieces?)`);
  const points = new Float64Array(3 * vertices), colours = new Uint8Array(3 * vertices);
  for (let v = 0; v < vertices; ++v) {
    for (let k = 0; k < 3; ++k) points[3 * v + k] = view.getFloat64(27 * v + 8 * k, true);
    for (let k = 0; k < 3; ++k) colours[3 * v + k] = view.getUint8(27 * v + 24 + k);
  }
  const position = new Float32Array(9 * faces), colour = new Float32Array(9 * faces);
  const swatch = [];
  let at = 27 * vertices;
  for (let f = 0; f < faces; ++f, at += 18) {
    const region = view.getInt32(at + 13, true), cap = view.getUint8(at + 17);
    if (names[region]) ++names[region][cap ? 'caps' : 'faces'];
    if (!swatch[region]) swatch[region] = Array.from(colours.subarray(3 * view.getInt32(at + 1, true), 3 * view.getInt32(at + 1, true) + 3));
    for (let k = 0; k < 3; ++k) {
      const v = view.getInt32(at + 1 + 4 * k, true);
      for (let c = 0; c < 3; ++c) {
        position[9 * f + 3 * k + c] = points[3 * v + c];
        const base = colours[3 * v + c] / 255;
        colour[9 * f + 3 * k + c] = cap ? 0.45 * base + 0.55 : base;  // caps: the region's colour, lighter
      }
    }
  }
  return {position, colour, regions: names, swatch};
}

let pieces;
try {
  pieces = readPieces(plyFile);
} catch (error) {
  console.log(error.message);
  process.exit(2);
}
const three = process.env.VOLSKIN_THREE || path.join(projectDir, '.deps/three/node_modules/three');
if (!existsSync(path.join(three, 'build/three.module.js'))) {
  console.log(`three.js not found at ${three} (run scripts/install-deps.sh, or set VOLSKIN_THREE)`);
  process.exit(3);
}
const legend = pieces.regions.map((r, g) => {
  const [red, green, blue] = pieces.swatch[g] || [128, 128, 128];
  return `<span><i style="background:rgb(${red},${green},${blue})"></i>${r.name.replace(/[<>&]/g, '')}</span>`;
}).join('');
const page = `<!doctype html><html><head><meta charset="utf-8"><link rel="icon" href="data:,"><style>
  html, body { margin: 0; background: #3a4048; overflow: hidden; }
  #legend { position: absolute; left: 12px; bottom: 10px; right: 12px; color: #d8dde3;
            font: 14px/1.5 "DejaVu Sans", sans-serif; }
  #legend span { margin-right: 14px; white-space: nowrap; display: inline-block; }
  #legend i { display: inline-block; width: 12px; height: 12px; border-radius: 2px; margin-right: 5px; vertical-align: -1px; }
  #note { position: absolute; left: 12px; top: 8px; color: #8d97a1; font: 13px "DejaVu Sans", sans-serif; }
</style>
<script type="importmap">{"imports": {"three": "/three/build/three.module.js"}}</script></head>
<body><div id="note">closed region pieces, moved apart: mesh faces in the region's colour, caps lighter</div>
<div id="legend">${legend}</div>
<script type="module">
import * as THREE from 'three';
const [position, colour] = await Promise.all(['/position.bin', '/colour.bin'].map(async (u) => new Float32Array(await (await fetch(u)).arrayBuffer())));
const geometry = new THREE.BufferGeometry();
geometry.setAttribute('position', new THREE.BufferAttribute(position, 3));
geometry.setAttribute('color', new THREE.BufferAttribute(colour, 3));
if (${up === 'z'}) geometry.rotateX(-Math.PI / 2);
geometry.computeVertexNormals();
const mesh = new THREE.Mesh(geometry, new THREE.MeshStandardMaterial({vertexColors: true, roughness: 0.75, flatShading: true, side: THREE.DoubleSide}));
const scene = new THREE.Scene();
scene.background = new THREE.Color('#3a4048');
scene.add(mesh, new THREE.HemisphereLight('#ffffff', '#3b3f45', 2.0));
const box = new THREE.Box3().setFromObject(mesh), size = new THREE.Vector3(), centre = new THREE.Vector3();
box.getSize(size), box.getCenter(centre);
const alongX = size.x >= size.z;
const camera = new THREE.PerspectiveCamera(30, innerWidth / innerHeight, 0.01, 1000);
const a = THREE.MathUtils.degToRad(${azimuth}), e = THREE.MathUtils.degToRad(${elevation});
const side = alongX ? new THREE.Vector3(Math.sin(a), 0, Math.cos(a)) : new THREE.Vector3(Math.cos(a), 0, -Math.sin(a));
const direction = side.multiplyScalar(Math.cos(e)).setY(Math.sin(e)).normalize();
const radius = 0.5 * size.length();
const tanHalf = Math.tan(THREE.MathUtils.degToRad(camera.fov / 2));
const distance = 0.7 * radius / Math.min(tanHalf, tanHalf * camera.aspect);
camera.position.copy(centre).addScaledVector(direction, distance);
camera.near = distance / 100, camera.far = distance * 100;
camera.lookAt(centre);
camera.updateProjectionMatrix();
const sun = new THREE.DirectionalLight('#ffffff', 2.2);
sun.position.copy(camera.position).add(new THREE.Vector3(0, distance, 0));
scene.add(sun);
const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
renderer.setSize(innerWidth, innerHeight);
document.body.prepend(renderer.domElement);
renderer.render(scene, camera);
document.title = 'rendered';
</script></body></html>`;

const files = {
  '/index.html': {body: page, contentType: 'text/html'},
  '/position.bin': {body: Buffer.from(pieces.position.buffer), contentType: 'application/octet-stream'},
  '/colour.bin': {body: Buffer.from(pieces.colour.buffer), contentType: 'application/octet-stream'},
};
const origin = 'http://volskin.invalid';
await withBrowser('render', {width, height}, async (browser) => {
  const tab = await browser.newPage();
  const errors = [];
  tab.on('pageerror', (error) => errors.push(error.message));
  tab.on('console', (message) => { if (message.type() === 'error') errors.push(message.text()); });
  await tab.setRequestInterception(true);
  tab.on('request', (request) => {
    const url = new URL(request.url());
    if (url.origin !== origin) return request.abort();
    if (files[url.pathname]) return request.respond({status: 200, ...files[url.pathname]});
    const file = path.join(three, path.normalize(url.pathname.replace(/^\/three\//, '/')));
    if (url.pathname.startsWith('/three/') && file.startsWith(three) && existsSync(file))
      return request.respond({status: 200, contentType: 'text/javascript', body: readFileSync(file)});
    return request.respond({status: 404, body: ''});
  });
  await tab.goto(`${origin}/index.html`, {waitUntil: 'load'});
  await tab.waitForFunction(() => document.title === 'rendered', {timeout: 120000});
  if (errors.length) throw new Error(errors.join('; '));
  const png = await tab.screenshot({type: 'png', path: screenshotFile});
  const covered = await tab.evaluate(async (base64) => {
    const bytes = Uint8Array.from(atob(base64), (c) => c.charCodeAt(0));
    const bitmap = await createImageBitmap(new Blob([bytes], {type: 'image/png'}));
    const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
    const g = canvas.getContext('2d');
    g.drawImage(bitmap, 0, 0);
    const p = g.getImageData(0, 0, bitmap.width, bitmap.height).data;
    let n = 0;
    for (let i = 0; i < p.length; i += 4) n += Math.max(Math.abs(p[i] - 0x3a), Math.abs(p[i + 1] - 0x40), Math.abs(p[i + 2] - 0x48)) > 24;
    return n / (p.length / 4);
  }, Buffer.from(png).toString('base64'));
  console.log(JSON.stringify({regions: pieces.regions.filter(Boolean), screenshot: {file: screenshotFile, width, height, covered}}));
});
