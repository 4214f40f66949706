// Reads an ADOBE_nerf_asset glTF (.gltf JSON or .glb) in the browser: data URIs, gzip/zlib
// payloads (DecompressionStream, stopped as soon as a payload would exceed its shape) and GLB
// chunks, checking shapes and required keys. Errors name the file and the JSON path, as the
// CLI does. Keys, kinds and defaults come from web/gen/layout.js (generated from Rust).

import { LAYOUT } from "./gen/layout.js";

export class AssetError extends Error {
  constructor(file, path, message) {
    super(`${file}: ${path ? path + ": " : ""}${message}`);
    this.file = file;
    this.path = path;
  }
}

const ELEMENT_BYTES = { f16: 2, f32: 4, u8: 1, i32: 4 };

/// Most bytes a file may decode to in all (as the Rust reader's default Limits: 4 GiB), and
/// at most this many grid voxels.
const MAX_TOTAL_BYTES = 4 * 1024 ** 3;
const MAX_GRID_VOXELS = 2 ** 30;
const MAX_TABLE_VALUES = 2 ** 28;

/// Splits a GLB into its JSON text; a BIN chunk is ignored (SEMANTICS.md section 1).
function glbJson(file, bytes) {
  const dv = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  if (bytes.length < 20) throw new AssetError(file, "", "GLB shorter than its 12-byte header and one chunk");
  if (dv.getUint32(0, true) !== 0x46546c67) throw new AssetError(file, "", "not a GLB (bad magic)");
  if (dv.getUint32(4, true) !== 2) throw new AssetError(file, "", `GLB version ${dv.getUint32(4, true)} (only 2)`);
  if (dv.getUint32(8, true) !== bytes.length)
    throw new AssetError(file, "", `GLB header length ${dv.getUint32(8, true)} != file size ${bytes.length}`);
  const len = dv.getUint32(12, true);
  const type = dv.getUint32(16, true);
  if (type !== 0x4e4f534a) throw new AssetError(file, "", "the first GLB chunk is not JSON");
  if (len % 4 !== 0 || 20 + len > bytes.length) throw new AssetError(file, "", "GLB JSON chunk length is unaligned or past the end");
  return new TextDecoder("utf-8", { fatal: true }).decode(bytes.subarray(20, 20 + len));
}

function base64Bytes(file, path, s) {
  let b64 = s;
  if (s.startsWith("data:")) {
    const comma = s.indexOf(",");
    if (comma < 0) throw new AssetError(file, path, "data URI without a comma");
    b64 = s.slice(comma + 1);
  }
  if (!/^[A-Za-z0-9+/]*={0,2}$/.test(b64) || b64.length % 4 !== 0)
    throw new AssetError(file, path, "not standard padded base64");
  const bin = atob(b64);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

/// Inflates `bytes` with `format` into at most `expected` bytes; null when it does not
/// inflate to exactly that size.
async function inflate(bytes, format, expected) {
  const out = new Uint8Array(expected);
  let at = 0;
  try {
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream(format));
    const reader = stream.getReader();
    for (;;) {
      const { done, value } = await reader.read();
      if (done) break;
      if (at + value.length > expected) {
        await reader.cancel();
        return { tooBig: true };
      }
      out.set(value, at);
      at += value.length;
    }
  } catch (e) {
    return null;
  }
  return at === expected ? { data: out } : null;
}

function zlibHeader(b) {
  return b.length >= 2 && (b[0] & 0x0f) === 8 && ((b[0] << 8) | b[1]) % 31 === 0;
}

/// Decodes one payload to exactly `expected` bytes: gzip, zlib or raw, detected from the
/// bytes (SEMANTICS.md section 1).
async function payload(file, path, raw, expected) {
  const gz = raw.length >= 2 && raw[0] === 0x1f && raw[1] === 0x8b;
  if (gz || zlibHeader(raw)) {
    const r = await inflate(raw, gz ? "gzip" : "deflate", expected);
    if (r && r.data) return r.data;
    if (raw.length === expected) return raw;
    if (r && r.tooBig) throw new AssetError(file, path, `decompresses to more than the ${expected} bytes its shape allows`);
    throw new AssetError(file, path, `does not decompress to the ${expected} bytes its shape gives`);
  }
  if (raw.length !== expected) throw new AssetError(file, path, `${raw.length} bytes, shape gives ${expected}`);
  return raw;
}

function shapeOf(file, ext, base, key) {
  const v = ext[key];
  if (!Array.isArray(v) || v.some((x) => typeof x !== "number" || !Number.isInteger(x) || x < 0))
    throw new AssetError(file, `${base}.${key}`, "must be an array of non-negative integers");
  return v;
}

function numberOf(file, ext, base, key, fallback) {
  let v = ext[key];
  if (v === undefined) return fallback;
  if (Array.isArray(v) && v.length === 1) v = v[0];
  if (typeof v !== "number" || !Number.isFinite(v)) throw new AssetError(file, `${base}.${key}`, "must be a finite number");
  return v;
}

function vectorOf(file, ext, base, key, n, fallback) {
  const v = ext[key];
  if (v === undefined) return fallback;
  if (!Array.isArray(v) || v.length !== n || v.some((x) => typeof x !== "number" || !Number.isFinite(x)))
    throw new AssetError(file, `${base}.${key}`, `must be an array of ${n} finite numbers`);
  return v;
}

const product = (s) => s.reduce((a, b) => a * b, 1);

/// Parses `bytes` (a .gltf or .glb named `file`) into the first extension node's arrays.
export async function loadAsset(file, bytes) {
  const isGlb = bytes.length >= 4 && bytes[0] === 0x67 && bytes[1] === 0x6c && bytes[2] === 0x54 && bytes[3] === 0x46;
  let text;
  try {
    text = isGlb ? glbJson(file, bytes) : new TextDecoder("utf-8", { fatal: true }).decode(bytes);
  } catch (e) {
    if (e instanceof AssetError) throw e;
    throw new AssetError(file, "", "not UTF-8 text");
  }
  let doc;
  try {
    doc = JSON.parse(text);
  } catch (e) {
    throw new AssetError(file, "", `not JSON: ${e.message}`);
  }
  if (typeof doc !== "object" || doc === null || Array.isArray(doc)) throw new AssetError(file, "", "the glTF document is not a JSON object");
  const nodes = Array.isArray(doc.nodes) ? doc.nodes : [];
  const index = nodes.findIndex((n) => n && n.extensions && n.extensions[LAYOUT.extension] !== undefined);
  if (index < 0) throw new AssetError(file, "nodes", `no node carries the ${LAYOUT.extension} extension`);
  const base = `nodes[${index}].extensions.${LAYOUT.extension}`;
  const ext = nodes[index].extensions[LAYOUT.extension];
  if (typeof ext !== "object" || ext === null || Array.isArray(ext)) throw new AssetError(file, base, "must be a JSON object");
  const D = LAYOUT.defaults;
  const nSpatial = numberOf(file, ext, base, "spatial_mlp_layer_num", D.spatial_mlp_layer_num);
  const nVdep = numberOf(file, ext, base, "vdep_mlp_layer_num", D.vdep_mlp_layer_num);
  for (const [k, n] of [["spatial_mlp_layer_num", nSpatial], ["vdep_mlp_layer_num", nVdep]])
    if (!Number.isInteger(n) || n < 1 || n > 64) throw new AssetError(file, `${base}.${k}`, `${n} is not an integer in [1, 64]`);
  // Required keys: the generated list (for the default layer counts) plus the layer keys in force.
  const required = LAYOUT.fields.filter((f) => f.required && !/_mlp_l\d+_/.test(f.key)).map((f) => f.key);
  for (const [prefix, n] of [["spatial_mlp", nSpatial], ["vdep_mlp", nVdep]])
    for (let k = 0; k < n; k++)
      for (const part of ["weight", "bias"]) required.push(`${prefix}_l${k}_${part}`, `${prefix}_l${k}_${part}_shape`);
  const missing = required.filter((k) => ext[k] === undefined);
  if (missing.length) throw new AssetError(file, `${base}.${missing[0]}`, `required key ${missing[0]} is missing` + (missing.length > 1 ? ` (and ${missing.length - 1} more: ${missing.slice(1, 6).join(", ")})` : ""));

  // Every shape is checked before anything is decoded.
  const hgShape = shapeOf(file, ext, base, "hash_grid_shape");
  if (hgShape.length !== 3) throw new AssetError(file, `${base}.hash_grid_shape`, "must have 3 entries [levels, table size, features]");
  if (product(hgShape) > MAX_TABLE_VALUES) throw new AssetError(file, `${base}.hash_grid_shape`, `${product(hgShape)} values exceed the limit ${MAX_TABLE_VALUES}`);
  const res = shapeOf(file, ext, base, "hash_grid_res");
  if (res.length !== hgShape[0]) throw new AssetError(file, `${base}.hash_grid_res`, `${res.length} entries, hash_grid_shape says ${hgShape[0]} levels`);
  if (res.some((r) => r < 1 || r > 2 ** 24)) throw new AssetError(file, `${base}.hash_grid_res`, "each resolution must be in [1, 2^24]");
  const grids = {};
  for (const [key, shapeKey] of [["density", "density_shape"], ["distance_grid", "distance_grid_shape"]]) {
    const s = shapeOf(file, ext, base, shapeKey);
    if (s.length !== 3 || s.includes(0)) throw new AssetError(file, `${base}.${shapeKey}`, "must be three positive sizes");
    if (product(s) > MAX_GRID_VOXELS) throw new AssetError(file, `${base}.${shapeKey}`, `${product(s)} voxels exceed the limit ${MAX_GRID_VOXELS}`);
    grids[key] = s;
  }
  const layers = { spatial: [], vdep: [] };
  let total = product(hgShape) * 2 + product(grids.density) + product(grids.distance_grid);
  for (const [which, n] of [["spatial", nSpatial], ["vdep", nVdep]])
    for (let k = 0; k < n; k++) {
      const w = product(shapeOf(file, ext, base, `${which}_mlp_l${k}_weight_shape`));
      const b = product(shapeOf(file, ext, base, `${which}_mlp_l${k}_bias_shape`));
      layers[which].push({ w, b });
      total += 4 * (w + b);
    }
  if (total > MAX_TOTAL_BYTES) throw new AssetError(file, base, `decodes to ${total} bytes, over the limit ${MAX_TOTAL_BYTES}`);

  const get = async (key, count, element) => {
    const path = `${base}.${key}`;
    if (typeof ext[key] !== "string") throw new AssetError(file, path, "must be a string holding a base64 data URI");
    const bytes = await payload(file, path, base64Bytes(file, path, ext[key]), count * ELEMENT_BYTES[element]);
    return bytes;
  };
  const f32 = (file2, path, bytes) => {
    const copy = new Uint8Array(bytes.length);
    copy.set(bytes);
    const a = new Float32Array(copy.buffer);
    for (let i = 0; i < a.length; i++) if (!Number.isFinite(a[i])) throw new AssetError(file2, path, `element ${i} is not finite`);
    return a;
  };
  const table = await get("hash_grid", product(hgShape), "f16");
  const mlp = {};
  for (const which of ["spatial", "vdep"]) {
    mlp[which] = [];
    for (let k = 0; k < layers[which].length; k++) {
      const { w, b } = layers[which][k];
      const wk = `${which}_mlp_l${k}_weight`, bk = `${which}_mlp_l${k}_bias`;
      const weight = f32(file, `${base}.${wk}`, await get(wk, w, "f32"));
      const bias = f32(file, `${base}.${bk}`, await get(bk, b, "f32"));
      if (bias.length === 0 || weight.length % bias.length !== 0)
        throw new AssetError(file, `${base}.${wk}`, `${weight.length} weights do not form n_in x ${bias.length}`);
      mlp[which].push({ weight, bias, nIn: weight.length / bias.length, nOut: bias.length });
    }
  }
  const density = await get("density", product(grids.density), "u8");
  const distance = await get("distance_grid", product(grids.distance_grid), "u8");
  const asset = {
    file,
    node: index,
    base,
    hashGrid: { shape: hgShape, res, table },
    mlp,
    density: { shape: grids.density, data: density, max: numberOf(file, ext, base, "density_max") },
    distance: { shape: grids.distance_grid, data: distance, max: numberOf(file, ext, base, "distance_max") },
    sigmaThreshold: numberOf(file, ext, base, "sigma_threshold"),
    bboxMin: vectorOf(file, ext, base, "bbox_min_xzy", 3, D.bbox_min_xzy),
    bboxMax: vectorOf(file, ext, base, "bbox_max_xzy", 3, D.bbox_max_xzy),
    warpBound: numberOf(file, ext, base, "warp_bound", D.warp_bound),
    viewdirPosFreq: numberOf(file, ext, base, "viewdir_pos_freq", D.viewdir_pos_freq),
    split: ext.split_diffuse_vdep === undefined ? D.split_diffuse_vdep : ext.split_diffuse_vdep,
    camera: {},
    colour: {
      background: vectorOf(file, ext, base, "background_color", 3, D.background_color),
      exposure: numberOf(file, ext, base, "exposure", D.exposure),
      gamma: numberOf(file, ext, base, "gamma", D.gamma),
      temperature: numberOf(file, ext, base, "color_temperature", D.color_temperature),
    },
  };
  if (typeof asset.split !== "boolean") throw new AssetError(file, `${base}.split_diffuse_vdep`, "must be a JSON boolean");
  for (const k of ["dist", "elev", "azim"]) {
    asset.camera[k] = numberOf(file, ext, base, `camera_${k}`, D[`camera_${k}`]);
    const mm = vectorOf(file, ext, base, `camera_${k}_minmax`, 2, D[`camera_${k}_minmax`]);
    if (mm[0] > mm[1]) throw new AssetError(file, `${base}.camera_${k}_minmax`, "min > max");
    asset.camera[`${k}Range`] = mm;
  }
  asset.camera.lookat = vectorOf(file, ext, base, "camera_lookat_xyz", 3, D.camera_lookat_xyz);
  for (let a = 0; a < 3; a++)
    if (!(asset.bboxMax[a] > asset.bboxMin[a])) throw new AssetError(file, `${base}.bbox_max_xzy`, "bbox max must exceed min on every axis");
  if (!(asset.colour.gamma > 0)) throw new AssetError(file, `${base}.gamma`, "must be > 0");
  if (!(asset.sigmaThreshold > 0)) throw new AssetError(file, `${base}.sigma_threshold`, "must be > 0");
  return asset;
}
