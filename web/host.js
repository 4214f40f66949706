// The CPU side of rendering an asset with nerf.wgsl, as nerf-asset-core and nerf-asset-wgpu
// do it: the prepared model (weight unpacking, q_tau, step length, grid spacing), the orbit
// camera, the tone scale and the wavefront's work bounds. f32 arithmetic is reproduced with
// Math.fround in Rust's operation order; web/gen/layout.js carries Rust's own results for a
// few inputs, which the browser test compares (selfCheck below).

import { LAYOUT } from "./gen/layout.js";

const f = Math.fround;
const C = LAYOUT.constants;

export class ModelError extends Error {}

function len3(v) {
  return f(Math.sqrt(f(f(f(v[0] * v[0]) + f(v[1] * v[1])) + f(v[2] * v[2]))));
}
function normalize(v) {
  const r = f(1 / len3(v));
  return v.map((x) => f(x * r));
}
function cross(a, b) {
  return [
    f(f(a[1] * b[2]) - f(a[2] * b[1])),
    f(f(a[2] * b[0]) - f(a[0] * b[2])),
    f(f(a[0] * b[1]) - f(a[1] * b[0])),
  ];
}

/// SEMANTICS.md section 8: smallest q in [0, 255] with (density_max * q) / 255 > ln(sigma_threshold).
export function qTau(densityMax, sigmaThreshold) {
  const tau = f(Math.log(f(sigmaThreshold)));
  for (let q = 0; q <= 255; q++) if (f(f(f(densityMax) * q) / 255) > tau) return q;
  return 256;
}

/// SEMANTICS.md section 3, weight_layout "readme": stored 4x4 blocks to logical W[i * n_out + o].
function unpackReadme(stored, nIn, nOut) {
  const out = new Float32Array(nIn * nOut);
  for (let i = 0; i < nIn; i++)
    for (let o = 0; o < nOut; o++)
      out[i * nOut + o] = stored[((((i >> 2) * (nOut >> 2) + (o >> 2)) * 4 + (i & 3)) * 4) + (o & 3)];
  return out;
}

/// The prepared model under the default conventions (the page renders those; the CLI's
/// --conventions alternatives are not offered here).
export function prepareModel(asset) {
  const [levels, tableSize, features] = asset.hashGrid.shape;
  const layers = (which) =>
    asset.mlp[which].map((l, k) => {
      // As the Rust validator: n_out is the bias's length, n_in the weight's other side.
      if (l.nOut % 4)
        throw new ModelError(`${asset.file}: ${asset.base}.${which}_mlp_l${k}_bias: ${l.nOut} outputs is not a multiple of 4 (the 4 x 4 weight blocks)`);
      if (l.nIn % 4)
        throw new ModelError(`${asset.file}: ${asset.base}.${which}_mlp_l${k}_weight: ${l.nIn} inputs is not a multiple of 4 (the 4 x 4 weight blocks)`);
      return { nIn: l.nIn, nOut: l.nOut, w: unpackReadme(l.weight, l.nIn, l.nOut), b: l.bias };
    });
  const spatial = layers("spatial"), vdep = layers("vdep");
  for (const [which, ls] of [["spatial", spatial], ["vdep", vdep]])
    for (let k = 1; k < ls.length; k++)
      if (ls[k].nIn !== ls[k - 1].nOut)
        throw new ModelError(`${asset.file}: ${asset.base}.${which}_mlp_l${k}_weight: n_in ${ls[k].nIn} != previous n_out ${ls[k - 1].nOut}`);
  if (spatial[0].nIn !== levels * features)
    throw new ModelError(`${asset.file}: ${asset.base}.spatial_mlp_l0_weight: n_in ${spatial[0].nIn} != levels x features = ${levels * features}`);
  const spatialOut = spatial[spatial.length - 1].nOut;
  if (spatialOut < 4) throw new ModelError(`${asset.file}: spatial MLP outputs ${spatialOut} values, at least 4 needed`);
  const nFeat = spatialOut - 4;
  const freqs = asset.viewdirPosFreq;
  if (vdep[0].nIn !== nFeat + 6 * freqs)
    throw new ModelError(`${asset.file}: ${asset.base}.vdep_mlp_l0_weight: n_in ${vdep[0].nIn} != ${nFeat} + 6 x ${freqs}`);
  const bboxMin = asset.bboxMin.map(f), bboxMax = asset.bboxMax.map(f);
  const extent = [0, 1, 2].map((a) => f(bboxMax[a] - bboxMin[a]));
  const s = asset.distance.shape;
  const spacing = [0, 1, 2].map((a) => f(extent[a] * f(1 / (Math.max(s[a], 2) - 1))));
  const width = Math.max(levels * features, nFeat + 6 * freqs, ...spatial.concat(vdep).flatMap((l) => [l.nIn, l.nOut]));
  const buckets = [C.WIDTH_BUCKET_0, C.WIDTH_BUCKET_1, C.WIDTH_BUCKET_2, C.WIDTH_BUCKET_3];
  const bucket = buckets.find((b) => width <= b);
  if (bucket === undefined) throw new ModelError(`${asset.file}: a layer ${width} wide exceeds the shader's widest bucket ${buckets[3]}`);
  return {
    levels, tableSize, features, res: asset.hashGrid.res, spatial, vdep, nFeat, freqs,
    split: asset.split, qTau: qTau(asset.density.max, asset.sigmaThreshold),
    densityShape: asset.density.shape, distanceShape: asset.distance.shape,
    bboxMin, bboxMax, warpBound: f(asset.warpBound),
    dt: f(len3(extent) / LAYOUT.march_steps), distanceSpacing: len3(spacing),
    densityMax: f(asset.density.max), distanceMax: f(asset.distance.max), bucket,
  };
}

/// `Params` bytes, laid out by the generated field offsets.
export function modelParams(m) {
  const S = LAYOUT.structs.Params;
  const buf = new ArrayBuffer(S.size);
  const u = new Uint32Array(buf), fl = new Float32Array(buf);
  const values = {
    levels: m.levels, table_size: m.tableSize, features: m.features,
    table_pow2: (m.tableSize & (m.tableSize - 1)) === 0 ? 1 : 0,
    grid_mode: LAYOUT.codes.grid_mode.codes.uniform_hash, warp: LAYOUT.codes.warp.codes.bound,
    feature_act: LAYOUT.codes.feature_act.codes.none, dir_enc: LAYOUT.codes.dir_enc.codes.sin3cos3,
    dir_pi: LAYOUT.codes.dir_pi.codes.false, color_mode: LAYOUT.codes.color_mode.codes.additive,
    grid_order: LAYOUT.codes.grid_order.codes.c, grid_align: LAYOUT.codes.grid_align.codes.node,
    n_spatial: m.spatial.length, n_vdep: m.vdep.length, n_feat: m.nFeat, freqs: m.freqs,
    split: m.split ? 1 : 0, q_tau: m.qTau,
    spatial_out: m.spatial[m.spatial.length - 1].nOut, vdep_out: m.vdep[m.vdep.length - 1].nOut,
    dens_shape: [...m.densityShape, 0], dist_shape: [...m.distanceShape, 0],
    bbox_min: [...m.bboxMin, m.warpBound], bbox_max: [...m.bboxMax, m.dt],
    scal: [m.distanceMax, m.distanceSpacing, m.densityMax, 0],
  };
  writeStruct(S, values, u, fl);
  return buf;
}

/// `Job` bytes.
export function jobParams(values) {
  const S = LAYOUT.structs.Job;
  const buf = new ArrayBuffer(S.size);
  writeStruct(S, values, new Uint32Array(buf), new Float32Array(buf));
  return buf;
}

function writeStruct(S, values, u, fl) {
  for (const fd of S.fields) {
    const v = values[fd.name] ?? (fd.type.startsWith("vec4") ? [0, 0, 0, 0] : 0);
    const at = fd.offset / 4;
    const arr = fd.type.includes("f32") ? fl : u;
    if (fd.type.startsWith("vec4")) for (let i = 0; i < 4; i++) arr[at + i] = v[i];
    else arr[at] = v;
  }
}

/// All layer weights and biases in one array, and the meta words: res[L], dense[L], then per
/// layer n_in, n_out, w_off, b_off (as nerf-asset-wgpu's pack_network).
export function packNetwork(m) {
  const meta = [...m.res, ...m.res.map(() => 0)];
  let size = 0;
  for (const l of m.spatial.concat(m.vdep)) size += l.w.length + l.b.length;
  const weights = new Float32Array(Math.max(size, 1));
  let at = 0;
  for (const l of m.spatial.concat(m.vdep)) {
    const wOff = at;
    weights.set(l.w, at);
    at += l.w.length;
    const bOff = at;
    weights.set(l.b, at);
    at += l.b.length;
    meta.push(l.nIn, l.nOut, wOff, bOff);
  }
  return { weights, meta: new Uint32Array(meta) };
}

/// SEMANTICS.md section 10 orbit camera; `deg2rad` as Rust's f32::to_radians.
export function orbitCamera(o, width, height) {
  const rad = (d) => f(f(d) * f(f(Math.PI) / 180));
  const e = rad(o.elev), a = rad(o.azim);
  const ce = f(Math.cos(e)), se = f(Math.sin(e)), ca = f(Math.cos(a)), sa = f(Math.sin(a));
  const dir = [f(ce * ca), f(ce * sa), se];
  const target = o.lookat.map(f);
  const eye = [0, 1, 2].map((i) => f(target[i] + f(f(o.dist) * dir[i])));
  const forward = normalize([0, 1, 2].map((i) => f(target[i] - eye[i])));
  const up0 = len3(cross(forward, [0, 0, 1])) < 1e-6 ? [0, 1, 0] : [0, 0, 1];
  const right = normalize(cross(forward, up0));
  const up = cross(right, forward);
  return { eye, forward, right, up, tanHalfFov: f(Math.tan(f(rad(o.fov_deg ?? LAYOUT.default_fov_deg) / 2))), width, height };
}

/// SEMANTICS.md section 10 supersampling, as nerf-asset-core's `ray::stratum_offset`: the
/// centre `(s + 0.5) / n` of stratum `s` of `n`.
export function stratumOffset(s, n) {
  return f(f(s + 0.5) / n);
}

/// The engine's sub-pixel sample positions, as `ray::subpixel` (checked by selfCheck).
export function subpixel(px, py, sx, sy, n) {
  return [f(px + stratumOffset(sx, n)), f(py + stratumOffset(sy, n))];
}

/// Sub-sample `k` of an n x n pixel (row-major strata, as nerf.wgsl's ray_init numbers them):
/// `camera` with its forward vector moved so that the 1-spp ray of every pixel (through the
/// pixel centre) passes through that stratum's centre instead. The average of the n x n
/// frames is the engine's n x n spp frame (each sub-sample clamped, equal weights).
export function stratumCamera(camera, k, n) {
  const [ox, oy] = subpixel(0, 0, k % n, Math.floor(k / n), n);
  const dx = (2 * (ox - 0.5) * camera.tanHalfFov) / camera.height;
  const dy = (-2 * (oy - 0.5) * camera.tanHalfFov) / camera.height;
  const forward = camera.forward.map((v, i) => f(v + dx * camera.right[i] + dy * camera.up[i]));
  return { ...camera, forward };
}

/// Clamps an orbit to the asset's ranges (an azimuth range spanning 360 degrees wraps).
export function clampOrbit(asset, o) {
  const c = asset.camera;
  const clamp = (v, r) => Math.min(Math.max(v, r[0]), r[1]);
  let azim = o.azim;
  if (c.azimRange[1] - c.azimRange[0] >= 360) azim = ((azim % 360) + 360) % 360;
  return { ...o, dist: clamp(o.dist, c.distRange), elev: clamp(o.elev, c.elevRange), azim: clamp(azim, c.azimRange) };
}

// SEMANTICS.md section 11, as nerf-asset-core's colour.rs (f64, rounded to f32 at the end).
function lobe(x, mu, s1, s2) {
  const t = (x - mu) / (x < mu ? s1 : s2);
  return Math.exp(-0.5 * t * t);
}
function cie(nm) {
  return [
    1.056 * lobe(nm, 599.8, 37.9, 31.0) + 0.362 * lobe(nm, 442.0, 16.0, 26.7) - 0.065 * lobe(nm, 501.1, 20.4, 26.2),
    0.821 * lobe(nm, 568.8, 46.9, 40.5) + 0.286 * lobe(nm, 530.9, 16.3, 31.1),
    1.217 * lobe(nm, 437.0, 11.8, 36.0) + 0.681 * lobe(nm, 459.0, 26.0, 13.8),
  ];
}
function blackbody(t) {
  const xyz = [0, 0, 0];
  for (let nm = 360; nm <= 830; nm++) {
    const l = nm * 1e-9;
    const b = 1 / (Math.pow(l, 5) * Math.expm1(1.438776877e-2 / (l * t)));
    const c = cie(nm);
    for (let i = 0; i < 3; i++) xyz[i] += b * c[i];
  }
  const M = [[3.2406, -1.5372, -0.4986], [-0.9689, 1.8758, 0.0415], [0.0557, -0.204, 1.057]];
  return M.map((r) => r[0] * xyz[0] + r[1] * xyz[1] + r[2] * xyz[2]);
}
export function whiteBalance(temperature) {
  const [lo, hi] = LAYOUT.temperature_range;
  const t = f(Math.min(Math.max(temperature, lo), hi));
  if (t === 6500) return [1, 1, 1];
  const w = blackbody(6500), c0 = blackbody(t);
  const floor = 1e-3 * Math.max(...c0);
  const c = c0.map((v) => Math.max(v, floor));
  const k = w.map((v, i) => v / c[i]);
  const lum = 0.2126 * k[0] + 0.7152 * k[1] + 0.0722 * k[2];
  return k.map((v) => f(v / lum));
}
/// Per-channel tone scale 2^(x / g) k^(1 / g).
export function toneScale(exposure, gamma, temperature) {
  const g = f(gamma);
  const e = Math.pow(2, f(exposure) / g);
  return whiteBalance(temperature).map((k) => f(e * Math.pow(k, 1 / g)));
}

/// nerf-asset-wgpu's WaveCosts: loop back-edges per sample, step and round.
export function waveCosts(m) {
  const mlpCost = (ls) => 1 + ls.reduce((s, l) => s + 1 + (l.nOut * (1 + l.nIn) + l.nOut), 0);
  const encode = 1 + m.levels * (1 + m.features + 8 * (1 + m.features));
  const colour = 6 * m.freqs + mlpCost(m.vdep);
  const sample = encode + mlpCost(m.spatial) + m.nFeat + colour + 16;
  const diag = len3([0, 1, 2].map((a) => f(m.bboxMax[a] - m.bboxMin[a])));
  const steps = Math.ceil(diag / m.dt);
  return { sample, step: 17, fixed: m.freqs + 16, maxIters: 2 * steps + 16, rayWords: C.STATE_WORDS };
}
export function slots(costs, budget) {
  const perSlot = C.STEPS_PER_SLOT * costs.step + costs.sample + 2;
  return Math.min(Math.max(Math.floor(Math.max(budget - costs.fixed, 0) / perSlot), 1), 4096);
}
export function maxRounds(costs, s) {
  return Math.ceil(costs.maxIters / Math.max(s, 1)) + 2;
}

/// Compares this file's functions with the values Rust computed (web/gen/layout.js: q_tau,
/// tone, orbit camera, clamping, sub-pixel positions, the round budget):
/// returns a list of mismatches (empty when all agree within 1e-6 relative).
export function selfCheck() {
  const bad = [];
  const close = (a, b) => Math.abs(a - b) <= 1e-6 * Math.max(1, Math.abs(b));
  for (const [m, t, q] of LAYOUT.reference.q_tau) if (qTau(m, t) !== q) bad.push(`q_tau(${m}, ${t}) = ${qTau(m, t)}, Rust ${q}`);
  for (const [x, g, t, s] of LAYOUT.reference.tone) {
    const ours = toneScale(x, g, t);
    if (!ours.every((v, i) => close(v, s[i]))) bad.push(`tone(${x}, ${g}, ${t}) = ${ours}, Rust ${s}`);
  }
  for (const c of LAYOUT.reference.cameras) {
    const ours = orbitCamera(c.orbit, 64, 48);
    for (const k of ["eye", "forward", "right", "up"])
      if (!ours[k].every((v, i) => Math.abs(v - c[k][i]) <= 1e-6)) bad.push(`camera ${JSON.stringify(c.orbit)} ${k} = ${ours[k]}, Rust ${c[k]}`);
    if (!close(ours.tanHalfFov, c.tan_half_fov)) bad.push(`tan_half_fov ${ours.tanHalfFov} vs ${c.tan_half_fov}`);
  }
  for (const c of LAYOUT.reference.clamp) {
    const r = c.ranges;
    const ours = clampOrbit({ camera: { distRange: r.dist, elevRange: r.elev, azimRange: r.azim } }, c.orbit);
    for (const k of ["dist", "elev", "azim"])
      if (!close(f(ours[k]), c.clamped[k])) bad.push(`clampOrbit(${JSON.stringify(r)}, ${JSON.stringify(c.orbit)}).${k} = ${ours[k]}, Rust ${c.clamped[k]}`);
  }
  for (const [px, py, sx, sy, n, x, y] of LAYOUT.reference.subpixel) {
    const ours = subpixel(px, py, sx, sy, n);
    if (ours[0] !== x || ours[1] !== y) bad.push(`subpixel(${px}, ${py}, ${sx}, ${sy}, ${n}) = ${ours}, Rust ${[x, y]}`);
  }
  for (const c of LAYOUT.reference.round_budget) {
    const ours = waveCosts(c.model);
    for (const k of Object.keys(c.costs))
      if (ours[k] !== c.costs[k]) bad.push(`waveCosts(${c.fixture}).${k} = ${ours[k]}, Rust ${c.costs[k]}`);
    for (const [budget, s, rounds] of c.budgets) {
      if (slots(ours, budget) !== s) bad.push(`slots(${c.fixture}, ${budget}) = ${slots(ours, budget)}, Rust ${s}`);
      if (maxRounds(ours, s) !== rounds) bad.push(`maxRounds(${c.fixture}, ${s}) = ${maxRounds(ours, s)}, Rust ${rounds}`);
    }
  }
  return bad;
}
