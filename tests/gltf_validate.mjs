// Runs the Khronos glTF validator (npm package gltf-validator) over one file.
//   node gltf_validate.mjs NODE_MODULES FILE
// NODE_MODULES is the folder holding gltf-validator (it lives in the build
// tree, not beside this script). Prints a summary line and every issue;
// exits 0 when the report has no error, 1 when it has, 2 when the file or
// the validator cannot be loaded.
import { createRequire } from 'node:module';
import { readFileSync } from 'node:fs';
import { basename, join } from 'node:path';

const [modules, file] = process.argv.slice(2);
if (!modules || !file) {
  console.error('usage: node gltf_validate.mjs NODE_MODULES FILE');
  process.exit(2);
}

let validator;
try {
  // createRequire resolves from the given folder, so the script needs no
  // node_modules of its own.
  validator = createRequire(join(modules, 'noop.js'))('gltf-validator');
} catch (e) {
  console.error(`cannot load gltf-validator from ${modules}: ${e.message}`);
  process.exit(2);
}

let bytes;
try {
  bytes = new Uint8Array(readFileSync(file));
} catch (e) {
  console.error(`cannot read ${file}: ${e.message}`);
  process.exit(2);
}

const severities = ['error', 'warning', 'info', 'hint'];
try {
  // The format follows the extension, so a .glb that is really JSON (or the
  // reverse) is an error rather than silently sniffed.
  const report = await validator.validateBytes(bytes, {
    uri: basename(file),
    format: file.toLowerCase().endsWith('.glb') ? 'glb' : 'gltf',
    maxIssues: 0,
    // Embedded buffers only: any external reference is itself a problem.
    externalResourceFunction: (uri) => Promise.reject(new Error(`external resource ${uri}`)),
  });
  const i = report.issues;
  console.log(`${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ` +
              `${i.numHints} hints (validator ${report.validatorVersion})`);
  for (const m of i.messages)
    console.log(`  ${severities[m.severity] ?? m.severity} ${m.code} ${m.pointer ?? ''}: ${m.message}`);
  process.exit(i.numErrors > 0 ? 1 : 0);
} catch (e) {
  console.error(`${file}: validator failed: ${e?.message ?? e}`);
  process.exit(2);
}
