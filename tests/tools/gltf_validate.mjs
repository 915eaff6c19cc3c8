// Validates one glTF/GLB file with the Khronos glTF Validator and prints a one-line JSON summary:
//   {"numErrors":N,"numWarnings":N,"numInfos":N,"numHints":N,"errors":[distinct codes],
//    "warnings":[distinct codes],"errorCounts":{code:n},"warningCounts":{code:n},
//    "missingResources":[uris],"messages":[first 20 errors/warnings as "CODE POINTER TEXT"]}
// Usage: node gltf_validate.mjs FILE   (gltf-validator found through NODE_PATH, or in
// <project>/.deps/validator/node_modules). External resources resolve beside FILE; a missing
// image is tolerated (reported in missingResources, its IO_ERROR dropped), a missing buffer is not.
// Exit code: 0 when validated (whatever the issues), 2 on usage or I/O problems, 3 when the
// validator package cannot be found.
import { createRequire } from 'node:module';
import { readFile } from 'node:fs/promises';
import path from 'node:path';
import { fileURLToPath } from 'node:url';

function loadValidator() {
  const require = createRequire(import.meta.url);
  try {
    return require('gltf-validator');
  } catch {
    const here = path.dirname(fileURLToPath(import.meta.url));
    const fallback = path.resolve(here, '../../.deps/validator/node_modules/gltf-validator');
    try {
      return require(fallback);
    } catch {
      return null;
    }
  }
}

const file = process.argv[2];
if (!file) {
  console.error('usage: node gltf_validate.mjs FILE');
  process.exit(2);
}
const validator = loadValidator();
if (!validator) {
  console.error('gltf-validator not found (set NODE_PATH)');
  process.exit(3);
}

let bytes;
try {
  bytes = new Uint8Array(await readFile(file));
} catch (e) {
  console.error(`${file}: ${e.message}`);
  process.exit(2);
}

const missing = [];
const isImage = (uri) => /\.(png|jpe?g|webp|ktx2|gif|bmp)$/i.test(uri);
const externalResourceFunction = async (uri) => {
  const resolved = path.resolve(path.dirname(file), decodeURIComponent(uri));
  try {
    return new Uint8Array(await readFile(resolved));
  } catch (e) {
    if (isImage(uri)) missing.push(uri);
    throw e.toString();
  }
};

try {
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction,
  });
  const messages = (report.issues && report.issues.messages) || [];
  const missingImage = (m) => m.code === 'IO_ERROR' && missing.some((uri) => m.message.includes(uri)) ||
      (m.code === 'IO_ERROR' && m.pointer && m.pointer.startsWith('/images/') && missing.length > 0);
  const kept = messages.filter((m) => !missingImage(m));
  const count = (severity) => kept.filter((m) => m.severity === severity).length;
  const counts = (severity) => {
    const out = {};
    for (const m of kept) if (m.severity === severity) out[m.code] = (out[m.code] || 0) + 1;
    return out;
  };
  const summary = {
    numErrors: count(0),
    numWarnings: count(1),
    numInfos: count(2),
    numHints: count(3),
    errors: Object.keys(counts(0)).sort(),
    warnings: Object.keys(counts(1)).sort(),
    errorCounts: counts(0),
    warningCounts: counts(1),
    missingResources: missing,
    messages: kept.filter((m) => m.severity <= 1).slice(0, 20)
        .map((m) => `${m.code} ${m.pointer || ''} ${m.message}`),
  };
  console.log(JSON.stringify(summary));
} catch (e) {
  console.error(`${file}: validator failed: ${e}`);
  process.exit(2);
}
