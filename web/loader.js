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

/// The Rust reader's default Limits (generated into web/gen/layout.js).
const {
  max_total_bytes: MAX_TOTAL_BYTES, max_grid_voxels: MAX_GRID_VOXELS, max_hash_values: MAX_TABLE_VALUES,
  max_mesh_vertices: MAX_MESH_VERTICES, max_mesh_faces: MAX_MESH_FACES,
} = LAYOUT.limits;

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
  // Later chunks (BIN) are not read, but their headers must fit the file, as glTF requires.
  for (let at = 20 + len; at < bytes.length; ) {
    if (at + 8 > bytes.length) throw new AssetError(file, "", `GLB chunk header at byte ${at} runs past the end`);
    const n = dv.getUint32(at, true);
    if (at + 8 + n > bytes.length) throw new AssetError(file, "", `GLB chunk at byte ${at} (${n} bytes) runs past the end of the file`);
    at += 8 + n;
  }
  return new TextDecoder("utf-8", { fatal: true, ignoreBOM: true }).decode(bytes.subarray(20, 20 + len));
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
/// inflate to exactly that size. Chunks are kept until the end, so a small payload claiming a
/// huge shape (an allocation bomb) costs only what it really inflates to.
async function inflate(bytes, format, expected) {
  const chunks = [];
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
      chunks.push(value);
      at += value.length;
    }
  } catch (e) {
    return null;
  }
  if (at !== expected) return null;
  const out = new Uint8Array(expected);
  let o = 0;
  for (const c of chunks) {
    out.set(c, o);
    o += c.length;
  }
  return { data: out };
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

/// Finite as an f32 (the Rust reader stores f32: 1e39 overflows to infinity there).
const finiteF32 = (x) => typeof x === "number" && Number.isFinite(Math.fround(x));

function numberOf(file, ext, base, key, fallback) {
  let v = ext[key];
  if (v === undefined) return fallback;
  if (Array.isArray(v) && v.length === 1) v = v[0];
  if (typeof v !== "number") throw new AssetError(file, `${base}.${key}`, "must be a number");
  if (!finiteF32(v)) throw new AssetError(file, `${base}.${key}`, `${v} is not a finite f32`);
  return v;
}

function vectorOf(file, ext, base, key, n, fallback) {
  const v = ext[key];
  if (v === undefined) return fallback;
  if (!Array.isArray(v) || v.length !== n || v.some((x) => typeof x !== "number"))
    throw new AssetError(file, `${base}.${key}`, `must be an array of ${n} numbers`);
  const bad = v.findIndex((x) => !finiteF32(x));
  if (bad >= 0) throw new AssetError(file, `${base}.${key}`, `element ${bad} (${v[bad]}) is not a finite f32`);
  return v;
}

const product = (s) => s.reduce((a, b) => a * b, 1);

/// Every present key of the extension has the JSON type its kind in the generated field list
/// says (the Rust reader's WRONG_TYPE), before any value is used.
function checkTypes(file, ext, base) {
  const ok = {
    payload: (v) => typeof v === "string",
    string: (v) => typeof v === "string",
    bool: (v) => typeof v === "boolean",
    shape: (v) => Array.isArray(v) && v.every((x) => typeof x === "number" && Number.isInteger(x) && x >= 0),
    integer: (v) => (typeof v === "number" && Number.isInteger(v)) || (Array.isArray(v) && v.length === 1 && Number.isInteger(v[0])),
    scalar: (v) => typeof v === "number" || (Array.isArray(v) && v.length === 1 && typeof v[0] === "number"),
    vector: (v) => Array.isArray(v) && v.every((x) => typeof x === "number"),
  };
  const want = {
    payload: "a string holding a base64 data URI", string: "a string", bool: "a JSON boolean",
    shape: "an array of non-negative integers", integer: "an integer", scalar: "a number", vector: "an array of numbers",
  };
  const kinds = new Map(LAYOUT.fields.map((f) => [f.key, f.kind]));
  for (const [key, v] of Object.entries(ext)) {
    let kind = kinds.get(key);
    // Layer keys beyond the generated defaults follow the pattern of layer 0.
    if (!kind) {
      const m = /^(spatial|vdep)_mlp_l\d+_(weight|bias)(_shape)?$/.exec(key);
      if (m) kind = m[3] ? "shape" : "payload";
    }
    if (kind && ok[kind] && !ok[kind](v)) throw new AssetError(file, `${base}.${key}`, `must be ${want[kind]}`);
  }
}

/// The keys a node must carry, for its layer counts.
function requiredKeys(ext) {
  const D = LAYOUT.defaults;
  const count = (k) => { const v = Array.isArray(ext[k]) ? ext[k][0] : ext[k]; return Number.isInteger(v) && v >= 1 && v <= 64 ? v : D[k]; };
  const required = LAYOUT.fields.filter((f) => f.required && !/_mlp_l\d+_/.test(f.key)).map((f) => f.key);
  for (const [prefix, n] of [["spatial_mlp", count("spatial_mlp_layer_num")], ["vdep_mlp", count("vdep_mlp_layer_num")]])
    for (let k = 0; k < n; k++)
      for (const part of ["weight", "bias"]) required.push(`${prefix}_l${k}_${part}`, `${prefix}_l${k}_${part}_shape`);
  return required;
}

function checkRequired(file, ext, base) {
  const missing = requiredKeys(ext).filter((k) => ext[k] === undefined);
  if (missing.length) throw new AssetError(file, `${base}.${missing[0]}`, `required key ${missing[0]} is missing` + (missing.length > 1 ? ` (and ${missing.length - 1} more: ${missing.slice(1, 6).join(", ")})` : ""));
}

/// The optional coarse mesh: all four keys once one is present, shapes within the limits,
/// payloads decoded (bounded) and checked: finite f16 vertices, face indices in range.
async function checkMesh(file, ext, base, get) {
  const keys = ["mesh_verts", "mesh_verts_shape", "mesh_faces", "mesh_faces_shape"];
  if (!keys.some((k) => ext[k] !== undefined)) return;
  const missing = keys.find((k) => ext[k] === undefined);
  if (missing) throw new AssetError(file, `${base}.${missing}`, `required key ${missing} is missing (the mesh keys come as a set of four)`);
  const vShape = shapeOf(file, ext, base, "mesh_verts_shape");
  const fShape = shapeOf(file, ext, base, "mesh_faces_shape");
  const nv = product(vShape), nf = product(fShape);
  if (nv / 3 > MAX_MESH_VERTICES) throw new AssetError(file, `${base}.mesh_verts_shape`, `${nv / 3} vertices, over the limit of ${MAX_MESH_VERTICES}`);
  if (nf / 3 > MAX_MESH_FACES) throw new AssetError(file, `${base}.mesh_faces_shape`, `${nf / 3} faces, over the limit of ${MAX_MESH_FACES}`);
  const verts = await get("mesh_verts", nv, "f16");
  const faces = await get("mesh_faces", nf, "i32");
  if (nv % 3) throw new AssetError(file, `${base}.mesh_verts`, `length ${nv} is not a multiple of 3`);
  if (nf % 3) throw new AssetError(file, `${base}.mesh_faces`, `length ${nf} is not a multiple of 3`);
  const bad = firstNonFiniteF16(verts);
  if (bad) throw new AssetError(file, `${base}.mesh_verts`, `${bad.count} non-finite values, first at index ${bad.first}`);
  const dv = new DataView(faces.buffer, faces.byteOffset, faces.byteLength);
  const n = nv / 3;
  for (let i = 0; i < nf; i++) {
    const x = dv.getInt32(4 * i, true);
    if (x < 0 || x >= n) throw new AssetError(file, `${base}.mesh_faces`, `indices outside [0, ${n}), first mesh_faces[${i}] = ${x}`);
  }
}

/// f16 with all exponent bits set is Inf or NaN: the count and first index of those, or null.
function firstNonFiniteF16(bytes) {
  let first = -1, count = 0;
  for (let i = 0; i + 1 < bytes.length; i += 2)
    if ((bytes[i + 1] & 0x7c) === 0x7c) {
      if (first < 0) first = i / 2;
      count++;
    }
  return first < 0 ? null : { first, count };
}


/// Parses `bytes` (a .gltf or .glb named `file`) into the first extension node's arrays.
export async function loadAsset(file, bytes) {
  const isGlb = bytes.length >= 4 && bytes[0] === 0x67 && bytes[1] === 0x6c && bytes[2] === 0x54 && bytes[3] === 0x46;
  let text;
  try {
    // ignoreBOM keeps a byte-order mark in the text, where JSON.parse refuses it (as the
    // Rust reader does: glTF forbids one).
    text = isGlb ? glbJson(file, bytes) : new TextDecoder("utf-8", { fatal: true, ignoreBOM: true }).decode(bytes);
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
  // The references a viewer would follow must name existing nodes (glTF-Validator's
  // UNRESOLVED_REFERENCE, which the CLI reports too).
  const inRange = (i) => Number.isInteger(i) && i >= 0 && i < nodes.length;
  (Array.isArray(doc.scenes) ? doc.scenes : []).forEach((sc, si) =>
    (sc && Array.isArray(sc.nodes) ? sc.nodes : []).forEach((n, k) => {
      if (!inRange(n)) throw new AssetError(file, `scenes[${si}].nodes[${k}]`, `refers to node ${n}, which does not exist`);
    }));
  nodes.forEach((nd, ni) =>
    (nd && Array.isArray(nd.children) ? nd.children : []).forEach((n, k) => {
      if (!inRange(n)) throw new AssetError(file, `nodes[${ni}].children[${k}]`, `refers to node ${n}, which does not exist`);
    }));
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
  const freq = numberOf(file, ext, base, "viewdir_pos_freq", D.viewdir_pos_freq);
  if (!Number.isInteger(freq) || freq < 0 || freq > 64) throw new AssetError(file, `${base}.viewdir_pos_freq`, `${freq} is not an integer in [0, 64]`);
  checkTypes(file, ext, base);
  checkRequired(file, ext, base);
  // The page shows the first extension node; the others must at least be complete, as the
  // Rust reader requires of every node.
  nodes.forEach((n, i) => {
    const other = i > index && n && n.extensions && n.extensions[LAYOUT.extension];
    if (other && typeof other === "object" && !Array.isArray(other)) {
      const b = `nodes[${i}].extensions.${LAYOUT.extension}`;
      checkTypes(file, other, b);
      checkRequired(file, other, b);
    }
  });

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
      for (const [part, count] of [["weight", w], ["bias", b]])
        if (4 * count > MAX_TOTAL_BYTES) throw new AssetError(file, `${base}.${which}_mlp_l${k}_${part}_shape`, `${count} values, over the limit of ${MAX_TOTAL_BYTES / 4}`);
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
    const first = a.findIndex((x) => !Number.isFinite(x));
    if (first >= 0) throw new AssetError(file2, path, `${a.reduce((n, x) => n + !Number.isFinite(x), 0)} non-finite values, first at index ${first}`);
    return a;
  };
  const table = await get("hash_grid", product(hgShape), "f16");
  // Inf or NaN in the table would poison every sample that touches it.
  const badTable = firstNonFiniteF16(table);
  if (badTable) throw new AssetError(file, `${base}.hash_grid`, `${badTable.count} non-finite values, first at index ${badTable.first}`);
  const mlp = {};
  for (const which of ["spatial", "vdep"]) {
    mlp[which] = [];
    for (let k = 0; k < layers[which].length; k++) {
      const { w, b } = layers[which][k];
      const wk = `${which}_mlp_l${k}_weight`, bk = `${which}_mlp_l${k}_bias`;
      const weight = f32(file, `${base}.${wk}`, await get(wk, w, "f32"));
      const bias = f32(file, `${base}.${bk}`, await get(bk, b, "f32"));
      if (bias.length === 0) throw new AssetError(file, `${base}.${bk}`, "an empty bias: the layer has no outputs");
      if (weight.length % bias.length !== 0)
        throw new AssetError(file, `${base}.${wk}`, `${weight.length} weights do not form n_in x ${bias.length}`);
      mlp[which].push({ weight, bias, nIn: weight.length / bias.length, nOut: bias.length });
    }
  }
  const density = await get("density", product(grids.density), "u8");
  const distance = await get("distance_grid", product(grids.distance_grid), "u8");
  await checkMesh(file, ext, base, get);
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
  // The ranges the Rust validator holds every value to (OUT_OF_RANGE there).
  for (const [key, v] of [["gamma", asset.colour.gamma], ["color_temperature", asset.colour.temperature], ["warp_bound", asset.warpBound], ["sigma_threshold", asset.sigmaThreshold]])
    if (!(v > 0)) throw new AssetError(file, `${base}.${key}`, `${key} = ${v}, expected > 0`);
  for (const [key, v] of [["density_max", asset.density.max], ["distance_max", asset.distance.max]])
    if (!(v >= 0)) throw new AssetError(file, `${base}.${key}`, `${key} = ${v}, expected >= 0`);
  return asset;
}

/// The most bytes the page downloads for one asset (an asset server cannot make it allocate
/// without bound).
export const MAX_FETCH_BYTES = 2 * 1024 ** 3;

/// Bytes of a URL, at most `limit`: a Content-Length over the limit is refused before the
/// body is read, and the body is read as a stream, cancelled as soon as it passes the limit.
export async function fetchBytes(url, limit = MAX_FETCH_BYTES) {
  const abort = new AbortController();
  const r = await fetch(url, { signal: abort.signal });
  if (!r.ok) throw new Error(`${url}: HTTP ${r.status} ${(await r.text()).trim()}`);
  return readLimited(r, url, limit, abort);
}

/// The body of `response` (from `url`), at most `limit` bytes; `abort` ends the request.
export async function readLimited(response, url, limit, abort = null) {
  const tooBig = async (what, reader = null) => {
    if (reader) await reader.cancel(`over the ${limit}-byte limit`).catch(() => {});
    abort?.abort();
    return new Error(`${url}: ${what}, over the page's limit of ${limit} bytes`);
  };
  const header = response.headers.get("content-length");
  const declared = header === null || header === "" ? null : Number(header);
  if (declared !== null && declared > limit) throw await tooBig(`Content-Length ${header}`);
  if (!response.body) return new Uint8Array(0);
  const reader = response.body.getReader();
  // With a (believable) Content-Length the bytes go straight into one buffer.
  let out = Number.isSafeInteger(declared) && declared >= 0 ? new Uint8Array(declared) : new Uint8Array(64 * 1024);
  let n = 0;
  for (;;) {
    const { done, value } = await reader.read();
    if (done) break;
    if (n + value.byteLength > limit) throw await tooBig(`more than ${n + value.byteLength} bytes sent`, reader);
    if (n + value.byteLength > out.byteLength) {
      const grown = new Uint8Array(Math.min(limit, Math.max(2 * out.byteLength, n + value.byteLength)));
      grown.set(out.subarray(0, n));
      out = grown;
    }
    out.set(value, n);
    n += value.byteLength;
  }
  return n === out.byteLength ? out : out.slice(0, n);
}
