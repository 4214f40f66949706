// Runs the Khronos glTF-Validator (npm package `gltf-validator`) on one .gltf/.glb file.
//
// Usage: node tools/gltf-validate.mjs FILE
// Prints the validator's report as JSON on stdout; exit 0 with no errors, 1 with errors,
// 2 when it cannot run (no file, validator not installed).
// The validator module is found at $NERF_ASSET_GLTF_VALIDATOR_MODULE, else at
// ${CARGO_TARGET_DIR:-<repo>/target}/tools/node_modules/gltf-validator, where
// `npm install --prefix target/tools gltf-validator` puts it.
import fs from "node:fs";
import path from "node:path";
import { createRequire } from "node:module";
import { fileURLToPath } from "node:url";

const file = process.argv[2];
if (!file) {
  console.error("usage: node tools/gltf-validate.mjs FILE");
  process.exit(2);
}
const repo = path.resolve(path.dirname(fileURLToPath(import.meta.url)), "..");
const targetDir = process.env.CARGO_TARGET_DIR
  ? path.resolve(process.env.CARGO_TARGET_DIR)
  : path.join(repo, "target");
const modulePath =
  process.env.NERF_ASSET_GLTF_VALIDATOR_MODULE ||
  path.join(targetDir, "tools", "node_modules", "gltf-validator");

let validator;
try {
  validator = createRequire(import.meta.url)(modulePath);
} catch (e) {
  console.error(`gltf-validator not found at ${modulePath}: ${e.message}`);
  console.error("install it with: npm install --prefix target/tools gltf-validator");
  process.exit(2);
}

let bytes;
try {
  bytes = new Uint8Array(fs.readFileSync(file));
} catch (e) {
  console.error(`cannot read ${file}: ${e.message}`);
  process.exit(2);
}

const dir = path.dirname(path.resolve(file));
try {
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 1000,
    // External files next to the asset; data URIs are handled by the validator itself.
    externalResourceFunction: (uri) =>
      new Promise((resolve, reject) => {
        fs.readFile(path.join(dir, decodeURIComponent(uri)), (err, data) =>
          err ? reject(err.toString()) : resolve(new Uint8Array(data)),
        );
      }),
  });
  console.log(JSON.stringify(report, null, 2));
  process.exit(report.issues.numErrors > 0 ? 1 : 0);
} catch (e) {
  console.error(`validator failed on ${file}: ${e}`);
  process.exit(2);
}
