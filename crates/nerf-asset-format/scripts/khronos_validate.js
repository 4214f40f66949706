// Runs the Khronos glTF-Validator (npm package gltf-validator) on each file argument.
const validator = require('gltf-validator');
const fs = require('fs');
(async () => {
  for (const f of process.argv.slice(2)) {
    const data = new Uint8Array(fs.readFileSync(f));
    const r = await validator.validateBytes(data, {maxIssues: 50});
    console.log(f, 'errors', r.issues.numErrors, 'warnings', r.issues.numWarnings, 'infos', r.issues.numInfos);
    for (const m of r.issues.messages) console.log('  ', m.severity, m.code, m.pointer, m.message);
  }
})();
