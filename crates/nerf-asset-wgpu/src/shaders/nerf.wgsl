// Every stage of SEMANTICS.md as WGSL compute kernels. Each function transcribes the scalar
// reference in nerf-asset-core (reference.rs, model.rs) in the same operation order, so that
// the CPU and this backend agree within SEMANTICS.md section 14.
//
// `MAXW` and `CONSTANTS` are substituted by the host (pipelines.rs): the widest vector any layer, the encoding
// or the vdep input needs, rounded up to a bucket, so private arrays fit every asset shape.

const MAXW: u32 = {{MAXW}}u;

// Hash primes and the codes of the `Params` enum fields and `Job.flags`, generated from Rust
// (layout.rs `wgsl_constants`), so the shader cannot drift from the host.
{{CONSTANTS}}
const WG: u32 = 64u;
const BIG: f32 = 3.0e38;

// Per-model constants (layout mirrored by `ModelParams` in layout.rs).
struct Params {
    levels: u32,
    table_size: u32,
    features: u32,
    table_pow2: u32,
    grid_mode: u32,      // GRID_MODE_*
    warp: u32,           // WARP_*
    feature_act: u32,    // FEATURE_ACT_*
    dir_enc: u32,        // DIR_ENC_*
    dir_pi: u32,
    color_mode: u32,     // COLOR_MODE_*
    grid_order: u32,     // GRID_ORDER_*
    grid_align: u32,     // GRID_ALIGN_*
    n_spatial: u32,      // spatial layer count
    n_vdep: u32,         // vdep layer count
    n_feat: u32,         // spatial outputs - 4
    freqs: u32,          // viewdir_pos_freq
    split: u32,          // split_diffuse_vdep
    q_tau: u32,
    spatial_out: u32,
    vdep_out: u32,
    dens_shape: vec4<u32>,
    dist_shape: vec4<u32>,
    bbox_min: vec4<f32>, // w: warp_bound
    bbox_max: vec4<f32>, // w: dt
    scal: vec4<f32>,     // x: distance_max, y: distance spacing m, z: density_max
    blocks: vec4<u32>,   // skip blocks per axis, w: word offset of their bits in `distance`
}

// Per-dispatch values (layout mirrored by `JobParams` in layout.rs).
struct Job {
    count: u32,          // items in this dispatch
    offset: u32,         // global index of item 0 (render: first pixel of the tile)
    level: u32,          // hash_indices: level
    flags: u32,          // render: FLAG_DISTANCE_SKIP | FLAG_OCCUPANCY_SKIP | FLAG_BLOCK_SKIP
    width: u32,
    height: u32,
    spp_side: u32,
    aux: u32,            // view: offset of the directions in `input`; render: words per ray
    shape: vec4<u32>,    // density_nodes: grid shape; render: see the renderer section
    eye: vec4<f32>,      // w: tan(fov / 2)
    forward: vec4<f32>,
    right: vec4<f32>,
    up: vec4<f32>,
    background: vec4<f32>,
    tone: vec4<f32>,     // xyz: per-channel tone scale 2^(x/g) k^(1/g) (core `Tone::scale`)
}

@group(0) @binding(0) var<uniform> P: Params;
@group(0) @binding(1) var<storage, read> table: array<u32>;
@group(0) @binding(2) var<storage, read> weights: array<f32>;
// lmeta: res[L], dense[L], then per layer (spatial then vdep) n_in, n_out, w_off, b_off.
@group(0) @binding(3) var<storage, read> lmeta: array<u32>;
@group(0) @binding(4) var<storage, read> density: array<u32>;
@group(0) @binding(5) var<storage, read> distance: array<u32>;

@group(1) @binding(0) var<uniform> J: Job;
@group(1) @binding(1) var<storage, read> input: array<f32>;
@group(1) @binding(2) var<storage, read_write> output: array<u32>;

var<private> hbuf: array<f32, MAXW>;
var<private> hout: array<f32, MAXW>;
var<private> denc: array<f32, MAXW>;
var<private> fsum: array<f32, MAXW>;

var<workgroup> wstats: array<atomic<u32>, 5>;

fn item_index(wid: vec3<u32>, nwg: vec3<u32>, lid: vec3<u32>) -> u32 {
    return (wid.y * nwg.x + wid.x) * WG + lid.x;
}

fn sigmoid(x: f32) -> f32 {
    return 1.0 / (1.0 + exp(-x));
}

// ---- decoding ---------------------------------------------------------------------------

// f16 element `e` of the table, decoded exactly (subnormals by hand: some drivers flush them).
fn table_at(e: u32) -> f32 {
    let w = table[e >> 1u];
    let bits = select(w & 0xffffu, w >> 16u, (e & 1u) == 1u);
    if ((bits & 0x7c00u) == 0u) {
        let m = f32(bits & 0x3ffu) * 5.9604645e-8;
        return select(m, -m, (bits & 0x8000u) != 0u);
    }
    return unpack2x16float(bits).x;
}

fn density_q(i: u32) -> u32 {
    return (density[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
}

fn distance_q(i: u32) -> u32 {
    return (distance[i >> 2u] >> ((i & 3u) * 8u)) & 0xffu;
}

// ---- hash-grid encoding (SEMANTICS.md section 4) -----------------------------------------

fn warp_point(p: vec3<f32>) -> vec3<f32> {
    var u: vec3<f32>;
    if (P.warp == WARP_BOUND) {
        u = (p / P.bbox_min.w + 1.0) / 2.0;
    } else {
        u = (p - P.bbox_min.xyz) / (P.bbox_max.xyz - P.bbox_min.xyz);
    }
    return clamp(u, vec3<f32>(0.0), vec3<f32>(1.0));
}

fn level_x(u: vec3<f32>, res: u32) -> vec3<f32> {
    let r = f32(res);
    if (P.grid_mode == GRID_MODE_UNIFORM_HASH) {
        return u * r;
    }
    return u * (r - 1.0) + vec3<f32>(0.5);
}

fn corner_offset(b: u32) -> vec3<u32> {
    return vec3<u32>(b & 1u, (b >> 1u) & 1u, (b >> 2u) & 1u);
}

fn corner_weight(w: vec3<f32>, b: u32) -> f32 {
    let wx = select(1.0 - w.x, w.x, (b & 1u) == 1u);
    let wy = select(1.0 - w.y, w.y, ((b >> 1u) & 1u) == 1u);
    let wz = select(1.0 - w.z, w.z, ((b >> 2u) & 1u) == 1u);
    return wx * wy * wz;
}

fn vertex_index(v: vec3<u32>, res: u32, dense: bool) -> u32 {
    let t = P.table_size;
    if (dense) {
        // res^3 <= T < 2^31 (checked on the host), so this cannot wrap.
        return (v.x + v.y * res + v.z * res * res) % t;
    }
    let h = (v.x * PRIME_X) ^ (v.y * PRIME_Y) ^ (v.z * PRIME_Z);
    if (P.table_pow2 == 1u) {
        return h & (t - 1u);
    }
    return h % t;
}

// Encodes `p` into hbuf[0 .. L * F].
fn encode_into(p: vec3<f32>) {
    let u = warp_point(p);
    let nl = P.levels;
    let nf = P.features;
    for (var l = 0u; l < nl; l++) {
        let res = lmeta[l];
        let dense = lmeta[nl + l] != 0u;
        let x = level_x(u, res);
        let cf = floor(x);
        let w = x - cf;
        let c = vec3<u32>(cf);
        for (var f = 0u; f < nf; f++) {
            hbuf[l * nf + f] = 0.0;
        }
        for (var b = 0u; b < 8u; b++) {
            let idx = vertex_index(c + corner_offset(b), res, dense);
            let wt = corner_weight(w, b);
            let base = (l * P.table_size + idx) * nf;
            for (var f = 0u; f < nf; f++) {
                hbuf[l * nf + f] += wt * table_at(base + f);
            }
        }
    }
}

// ---- MLPs (SEMANTICS.md sections 5 and 6) --------------------------------------------------

// Runs layers [first, first + count) on hbuf in place; ReLU on all but the last.
fn run_mlp(first: u32, count: u32) {
    let lbase = 2u * P.levels;
    for (var k = 0u; k < count; k++) {
        let d = lbase + 4u * (first + k);
        let n_in = lmeta[d];
        let n_out = lmeta[d + 1u];
        let w_off = lmeta[d + 2u];
        let b_off = lmeta[d + 3u];
        let last = k + 1u == count;
        for (var o = 0u; o < n_out; o++) {
            var acc = weights[b_off + o];
            for (var i = 0u; i < n_in; i++) {
                acc += hbuf[i] * weights[w_off + i * n_out + o];
            }
            if (!last) {
                acc = max(acc, 0.0);
            }
            hout[o] = acc;
        }
        for (var o = 0u; o < n_out; o++) {
            hbuf[o] = hout[o];
        }
    }
}

fn spatial_mlp() {
    run_mlp(0u, P.n_spatial);
}

fn vdep_mlp() {
    run_mlp(P.n_spatial, P.n_vdep);
}

fn feature_act(x: f32) -> f32 {
    if (P.feature_act == FEATURE_ACT_SIGMOID) {
        return sigmoid(x);
    }
    return x;
}

// Direction encoding of a unit direction into denc[0 .. 6 K].
fn encode_dir(d: vec3<f32>) {
    var s = select(1.0, 3.14159265358979323846, P.dir_pi == 1u);
    for (var k = 0u; k < P.freqs; k++) {
        let a = d * s;
        let o = 6u * k;
        if (P.dir_enc == DIR_ENC_SIN3COS3) {
            denc[o] = sin(a.x);
            denc[o + 1u] = sin(a.y);
            denc[o + 2u] = sin(a.z);
            denc[o + 3u] = cos(a.x);
            denc[o + 4u] = cos(a.y);
            denc[o + 5u] = cos(a.z);
        } else {
            denc[o] = sin(a.x);
            denc[o + 1u] = cos(a.x);
            denc[o + 2u] = sin(a.y);
            denc[o + 3u] = cos(a.y);
            denc[o + 4u] = sin(a.z);
            denc[o + 5u] = cos(a.z);
        }
        // Doubling is exact, as the reference's `scale0 * 2^k` is.
        s = s * 2.0;
    }
}

// Places denc after the n_feat features already in hbuf.
fn append_dir() {
    let nf = P.n_feat;
    for (var j = 0u; j < 6u * P.freqs; j++) {
        hbuf[nf + j] = denc[j];
    }
}

// ---- grids (SEMANTICS.md section 8) --------------------------------------------------------

fn grid_coord(p: vec3<f32>, n: vec3<u32>) -> vec3<f32> {
    let rel = (p - P.bbox_min.xyz) / (P.bbox_max.xyz - P.bbox_min.xyz);
    var g: vec3<f32>;
    if (P.grid_align == GRID_ALIGN_NODE) {
        g = rel * vec3<f32>(n - vec3<u32>(1u));
    } else {
        g = rel * vec3<f32>(n) - vec3<f32>(0.5);
    }
    return clamp(g, vec3<f32>(0.0), vec3<f32>(n - vec3<u32>(1u)));
}

fn grid_index(n: vec3<u32>, i: vec3<u32>) -> u32 {
    if (P.grid_order == GRID_ORDER_C) {
        return (i.x * n.y + i.y) * n.z + i.z;
    }
    return (i.z * n.y + i.y) * n.x + i.x;
}

fn occupied(p: vec3<f32>) -> bool {
    let n = P.dens_shape.xyz;
    let g = grid_coord(p, n);
    let i0 = vec3<u32>(floor(g));
    let i1 = min(i0 + vec3<u32>(1u), n - vec3<u32>(1u));
    var qmax = 0u;
    for (var b = 0u; b < 8u; b++) {
        let o = corner_offset(b);
        let i = select(i0, i1, o == vec3<u32>(1u));
        qmax = max(qmax, density_q(grid_index(n, i)));
    }
    return qmax >= P.q_tau;
}

// `occupied` for the march: the cell's skip block (nerf-asset-core blocks.rs), when empty,
// answers without reading the density grid. Same answer, fewer reads.
fn occupied_marching(p: vec3<f32>, use_blocks: bool) -> bool {
    if (use_blocks) {
        let b = vec3<u32>(floor(grid_coord(p, P.dens_shape.xyz))) / SKIP_BLOCK;
        let n = (b.x * P.blocks.y + b.y) * P.blocks.z + b.z;
        if (((distance[P.blocks.w + n / 32u] >> (n % 32u)) & 1u) == 1u) {
            return false;
        }
    }
    return occupied(p);
}

// distance = distance_max * (trilinear q / 255)^2.
fn distance_at(p: vec3<f32>) -> f32 {
    let n = P.dist_shape.xyz;
    let g = grid_coord(p, n);
    let gf = floor(g);
    let w = g - gf;
    let i0 = vec3<u32>(gf);
    let i1 = min(i0 + vec3<u32>(1u), n - vec3<u32>(1u));
    var acc = 0.0;
    for (var b = 0u; b < 8u; b++) {
        let o = corner_offset(b);
        let i = select(i0, i1, o == vec3<u32>(1u));
        acc += corner_weight(w, b) * (f32(distance_q(grid_index(n, i))) / 255.0);
    }
    return P.scal.x * (acc * acc);
}

// ---- stage probes ----------------------------------------------------------------------------

fn point_at(i: u32) -> vec3<f32> {
    return vec3<f32>(input[3u * i], input[3u * i + 1u], input[3u * i + 2u]);
}

@compute @workgroup_size(64)
fn hash_indices(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    let l = J.level;
    let res = lmeta[l];
    let dense = lmeta[P.levels + l] != 0u;
    let x = level_x(warp_point(point_at(i)), res);
    let c = vec3<u32>(floor(x));
    for (var b = 0u; b < 8u; b++) {
        output[8u * i + b] = vertex_index(c + corner_offset(b), res, dense);
    }
}

@compute @workgroup_size(64)
fn encode(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
          @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    encode_into(point_at(i));
    let n = P.levels * P.features;
    for (var j = 0u; j < n; j++) {
        output[n * i + j] = bitcast<u32>(hbuf[j]);
    }
}

@compute @workgroup_size(64)
fn spatial(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    encode_into(point_at(i));
    spatial_mlp();
    let n = P.spatial_out;
    for (var j = 0u; j < n; j++) {
        output[n * i + j] = bitcast<u32>(hbuf[j]);
    }
}

// input: raw features (n_feat per item), then at J.aux the directions (3 per item).
@compute @workgroup_size(64)
fn view(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    let nf = P.n_feat;
    for (var j = 0u; j < nf; j++) {
        hbuf[j] = feature_act(input[nf * i + j]);
    }
    let a = J.aux + 3u * i;
    encode_dir(normalize(vec3<f32>(input[a], input[a + 1u], input[a + 2u])));
    append_dir();
    vdep_mlp();
    let n = P.vdep_out;
    for (var j = 0u; j < n; j++) {
        output[n * i + j] = bitcast<u32>(hbuf[j]);
    }
}

// Raw spatial output 0 at node J.offset + i of a grid of J.shape, storage order.
@compute @workgroup_size(64)
fn density_nodes(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                 @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    let node = J.offset + i;
    let n = J.shape.xyz;
    var ijk: vec3<u32>;
    if (P.grid_order == GRID_ORDER_C) {
        ijk = vec3<u32>(node / (n.y * n.z), (node / n.z) % n.y, node % n.z);
    } else {
        ijk = vec3<u32>(node % n.x, (node / n.x) % n.y, node / (n.x * n.y));
    }
    let extent = P.bbox_max.xyz - P.bbox_min.xyz;
    var p: vec3<f32>;
    if (P.grid_align == GRID_ALIGN_NODE) {
        p = P.bbox_min.xyz + vec3<f32>(ijk) / vec3<f32>(max(n, vec3<u32>(2u)) - vec3<u32>(1u)) * extent;
    } else {
        p = P.bbox_min.xyz + (vec3<f32>(ijk) + vec3<f32>(0.5)) / vec3<f32>(n) * extent;
    }
    encode_into(p);
    spatial_mlp();
    output[i] = bitcast<u32>(hbuf[0]);
}

@compute @workgroup_size(64)
fn occupancy(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    output[i] = select(0u, 1u, occupied(point_at(i)));
}

@compute @workgroup_size(64)
fn distance_probe(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
                  @builtin(local_invocation_id) lid: vec3<u32>) {
    let i = item_index(wid, nwg, lid);
    if (i >= J.count) {
        return;
    }
    output[i] = bitcast<u32>(distance_at(point_at(i)));
}

// ---- renderer (SEMANTICS.md sections 9-11): a wavefront -------------------------------------
//
// One ray (pixel sub-sample) per invocation, its state in `rays`. `ray_init` sets rays up,
// each `ray_march` dispatch advances every live ray by a bounded amount of work (J.shape.x
// sample slots of at most J.shape.y march steps each), the host re-dispatches until no ray is
// live, then `ray_finish` (deferred colour only) and `resolve` write the pixels. Bounding the
// work per invocation keeps every invocation under Mesa llvmpipe's loop limiter (65535 loop
// back-edges per invocation, all loops together), which otherwise silently cuts long rays
// short. A ray's samples are taken in the same order with the same f32 operations however
// the work is split, so the result is the per-ray definition exactly.
//
// Render jobs use the `wave` pipeline layout: J, output (pixels), rays, counters.
// J.aux = words per ray; J.shape = (slots per round, steps per slot, stats offset, 0).

@group(1) @binding(4) var<storage, read_write> rays: array<u32>;
// counters[r]: rays still live after march round r; from J.shape.z: 5 stats per resolve
// workgroup (steps, evaluated, occupancy skips, distance skips, unused).
@group(1) @binding(5) var<storage, read_write> counters: array<atomic<u32>>;

// Ray state words (floats stored as their bits).
const R_D: u32 = 0u;       // direction, 3 words
const R_T: u32 = 3u;
const R_T1: u32 = 4u;
const R_TR: u32 = 5u;      // transmittance
const R_WT: u32 = 6u;      // sum of w * (t + dt / 2), for the depth
const R_WSUM: u32 = 7u;    // sum of w
const R_C: u32 = 8u;       // premultiplied C, 3 words (deferred: Cd until ray_finish)
const R_A: u32 = 11u;      // deferred A
const R_DONE: u32 = 12u;
const R_ROUNDS: u32 = 13u; // march rounds this ray took part in (= the global round index)
const R_STEPS: u32 = 14u;
const R_EVAL: u32 = 15u;
const R_SOCC: u32 = 16u;
const R_SDIST: u32 = 17u;
const R_FS: u32 = 18u;     // deferred Fs, n_feat words (present only in deferred)

fn rf(i: u32) -> f32 {
    return bitcast<f32>(rays[i]);
}

fn wf(i: u32, v: f32) {
    rays[i] = bitcast<u32>(v);
}

fn rv3(i: u32) -> vec3<f32> {
    return vec3<f32>(rf(i), rf(i + 1u), rf(i + 2u));
}

fn wv3(i: u32, v: vec3<f32>) {
    wf(i, v.x);
    wf(i + 1u, v.y);
    wf(i + 2u, v.z);
}

fn ray_count() -> u32 {
    return J.count * J.spp_side * J.spp_side;
}

fn is_deferred() -> bool {
    return P.split == 1u && P.color_mode == COLOR_MODE_DEFERRED;
}

// Unit direction through image position (fx, fy), as `Camera::ray_dir`.
fn ray_dir(fx: f32, fy: f32) -> vec3<f32> {
    let w = f32(J.width);
    let h = f32(J.height);
    let tanh = J.eye.w;
    let x = (2.0 * fx / w - 1.0) * tanh * w / h;
    let y = (1.0 - 2.0 * fy / h) * tanh;
    return normalize(J.forward.xyz + x * J.right.xyz + y * J.up.xyz);
}

// Ray r of the tile: sub-sample r % spp (row-major strata) of tile pixel r / spp.
@compute @workgroup_size(64)
fn ray_init(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
            @builtin(local_invocation_id) lid: vec3<u32>) {
    let r = item_index(wid, nwg, lid);
    if (r >= ray_count()) {
        return;
    }
    let n = J.spp_side;
    let spp = n * n;
    let pix = J.offset + r / spp;
    let sub = r % spp;
    let px = pix % J.width;
    let py = pix / J.width;
    let nn = f32(n);
    let fx = f32(px) + (f32(sub % n) + 0.5) / nn;
    let fy = f32(py) + (f32(sub / n) + 0.5) / nn;
    let d = ray_dir(fx, fy);
    let o = J.eye.xyz;

    // Slab test (SEMANTICS.md section 9.1).
    var hit = true;
    var tn = -BIG;
    var tf = BIG;
    for (var a = 0u; a < 3u; a++) {
        let lo = P.bbox_min[a];
        let hi = P.bbox_max[a];
        if (d[a] == 0.0) {
            if (o[a] < lo || o[a] > hi) {
                hit = false;
            }
        } else {
            let ta = (lo - o[a]) / d[a];
            let tb = (hi - o[a]) / d[a];
            tn = max(tn, min(ta, tb));
            tf = min(tf, max(ta, tb));
        }
    }
    let t0 = max(tn, 0.0);
    let base = r * J.aux;
    wv3(base + R_D, d);
    wf(base + R_T, select(0.0, t0, hit));
    wf(base + R_T1, select(0.0, tf, hit));
    wf(base + R_TR, 1.0);
    wf(base + R_WT, 0.0);
    wf(base + R_WSUM, 0.0);
    wv3(base + R_C, vec3<f32>(0.0));
    wf(base + R_A, 0.0);
    rays[base + R_DONE] = select(1u, 0u, hit && t0 < tf);
    for (var k = R_ROUNDS; k < J.aux; k++) {
        rays[base + k] = 0u; // counters, and Fs = 0.0 (all-zero bits)
    }
}

// Advances ray r by at most J.shape.x samples, each after at most J.shape.y march steps.
@compute @workgroup_size(64)
fn ray_march(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
             @builtin(local_invocation_id) lid: vec3<u32>) {
    let r = item_index(wid, nwg, lid);
    if (r >= ray_count()) {
        return;
    }
    let base = r * J.aux;
    if (rays[base + R_DONE] != 0u) {
        return;
    }
    let o = J.eye.xyz;
    let d = rv3(base + R_D);
    var t = rf(base + R_T);
    let t1 = rf(base + R_T1);
    var tr = rf(base + R_TR);
    var wt = rf(base + R_WT);
    var wsum = rf(base + R_WSUM);
    var color = rv3(base + R_C);
    var acc_a = rf(base + R_A);
    var steps = rays[base + R_STEPS];
    var evaluated = rays[base + R_EVAL];
    var skip_occ = rays[base + R_SOCC];
    var skip_dist = rays[base + R_SDIST];

    let dt = P.bbox_max.w;
    let m = P.scal.y;
    let dist_skip = (J.flags & FLAG_DISTANCE_SKIP) != 0u;
    let occ_skip = (J.flags & FLAG_OCCUPANCY_SKIP) != 0u;
    let block_skip = (J.flags & FLAG_BLOCK_SKIP) != 0u;
    let deferred = is_deferred();
    let nf = P.n_feat;
    if (!deferred) {
        encode_dir(d);
    }
    var done = false;
    for (var slot = 0u; slot < J.shape.x; slot++) {
        // Advance through skipped space to the next sample point, as the CPU's `advance`. A
        // step that no longer changes t in f32 ends the ray, as on the CPU.
        var found = false;
        var tm = 0.0;
        var p = vec3<f32>(0.0);
        for (var k = 0u; k < J.shape.y; k++) {
            if (!(t < t1)) {
                done = true;
                break;
            }
            steps++;
            tm = t + dt * 0.5;
            p = o + tm * d;
            if (dist_skip) {
                let s = distance_at(p);
                if (s > m + dt) {
                    // Whole steps keep the sample phase of the no-skip march (core ray::distance_jump).
                    let tj = t + floor((s - m) / dt) * dt;
                    skip_dist++;
                    if (tj <= t) {
                        done = true;
                        break;
                    }
                    t = tj;
                    continue;
                }
            }
            if (occ_skip && !occupied_marching(p, block_skip)) {
                let tj = t + dt;
                skip_occ++;
                if (tj <= t) {
                    done = true;
                    break;
                }
                t = tj;
                continue;
            }
            found = true;
            break;
        }
        if (done) {
            break;
        }
        if (!found) {
            continue;
        }
        evaluated++;
        encode_into(p);
        spatial_mlp();
        let s0 = hbuf[0];
        let s_rgb = vec3<f32>(hbuf[1], hbuf[2], hbuf[3]);
        let sigma = exp(min(s0, 15.0));
        let alpha = 1.0 - exp(-sigma * dt);
        let w = tr * alpha;
        // Features after activation move to the front of hbuf (reads stay ahead of writes).
        for (var j = 0u; j < nf; j++) {
            hbuf[j] = feature_act(hbuf[4u + j]);
        }
        if (deferred) {
            acc_a += w;
            color += w * vec3<f32>(sigmoid(s_rgb.x), sigmoid(s_rgb.y), sigmoid(s_rgb.z));
            let fs = base + R_FS;
            for (var j = 0u; j < nf; j++) {
                wf(fs + j, rf(fs + j) + w * hbuf[j]);
            }
        } else {
            append_dir();
            vdep_mlp();
            let v = vec3<f32>(hbuf[0], hbuf[1], hbuf[2]);
            var c: vec3<f32>;
            if (P.split == 0u) {
                c = vec3<f32>(sigmoid(v.x), sigmoid(v.y), sigmoid(v.z));
            } else if (P.color_mode == COLOR_MODE_ADDITIVE) {
                let diffuse = vec3<f32>(sigmoid(s_rgb.x), sigmoid(s_rgb.y), sigmoid(s_rgb.z));
                let spec = vec3<f32>(sigmoid(v.x), sigmoid(v.y), sigmoid(v.z));
                c = min(diffuse + spec, vec3<f32>(1.0));
            } else {
                let z = s_rgb + v;
                c = vec3<f32>(sigmoid(z.x), sigmoid(z.y), sigmoid(z.z));
            }
            color += w * c;
        }
        tr *= 1.0 - alpha;
        wt += w * tm;
        wsum += w;
        t += dt;
        if (tr < 1.0 / 255.0) {
            done = true;
            break;
        }
    }
    wf(base + R_T, t);
    wf(base + R_TR, tr);
    wf(base + R_WT, wt);
    wf(base + R_WSUM, wsum);
    wv3(base + R_C, color);
    wf(base + R_A, acc_a);
    rays[base + R_STEPS] = steps;
    rays[base + R_EVAL] = evaluated;
    rays[base + R_SOCC] = skip_occ;
    rays[base + R_SDIST] = skip_dist;
    let round = rays[base + R_ROUNDS];
    rays[base + R_ROUNDS] = round + 1u;
    if (done) {
        rays[base + R_DONE] = 1u;
    } else if (round < J.shape.z) {
        atomicAdd(&counters[round], 1u);
    }
}

// Deferred colour (SEMANTICS.md section 7): one vdep evaluation per ray with A > 0.
@compute @workgroup_size(64)
fn ray_finish(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
              @builtin(local_invocation_id) lid: vec3<u32>) {
    let r = item_index(wid, nwg, lid);
    if (r >= ray_count()) {
        return;
    }
    let base = r * J.aux;
    let acc_a = rf(base + R_A);
    var c = vec3<f32>(0.0);
    if (acc_a > 0.0) {
        let nf = P.n_feat;
        for (var j = 0u; j < nf; j++) {
            hbuf[j] = rf(base + R_FS + j) / acc_a;
        }
        encode_dir(rv3(base + R_D));
        append_dir();
        vdep_mlp();
        let spec = vec3<f32>(sigmoid(hbuf[0]), sigmoid(hbuf[1]), sigmoid(hbuf[2]));
        c = min(rv3(base + R_C) + acc_a * spec, vec3<f32>(acc_a));
    }
    wv3(base + R_C, c);
}

// One pixel per invocation: the mean of its sub-samples' final values. output: rgba (4 per
// pixel) then depth (1 per pixel) of the tile; stats per workgroup into counters.
@compute @workgroup_size(64)
fn resolve(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
           @builtin(local_invocation_id) lid: vec3<u32>) {
    if (lid.x == 0u) {
        for (var k = 0u; k < 5u; k++) {
            atomicStore(&wstats[k], 0u);
        }
    }
    workgroupBarrier();
    let i = item_index(wid, nwg, lid);
    if (i < J.count) {
        let spp = J.spp_side * J.spp_side;
        var sum = vec4<f32>(0.0);
        var wt = 0.0;
        var wsum = 0.0;
        var steps = 0u;
        var evaluated = 0u;
        var skip_occ = 0u;
        var skip_dist = 0u;
        for (var s = 0u; s < spp; s++) {
            let base = (i * spp + s) * J.aux;
            let tr = rf(base + R_TR);
            let toned = rv3(base + R_C) * J.tone.xyz;
            let rgb = clamp(toned + tr * J.background.xyz, vec3<f32>(0.0), vec3<f32>(1.0));
            sum += vec4<f32>(rgb, 1.0 - tr);
            wt += rf(base + R_WT);
            wsum += rf(base + R_WSUM);
            steps += rays[base + R_STEPS];
            evaluated += rays[base + R_EVAL];
            skip_occ += rays[base + R_SOCC];
            skip_dist += rays[base + R_SDIST];
        }
        // Depth weighted by all sub-samples' opacity weights.
        let px4 = sum / f32(spp);
        output[4u * i] = bitcast<u32>(px4.x);
        output[4u * i + 1u] = bitcast<u32>(px4.y);
        output[4u * i + 2u] = bitcast<u32>(px4.z);
        output[4u * i + 3u] = bitcast<u32>(px4.w);
        output[4u * J.count + i] = bitcast<u32>(select(0.0, wt / wsum, wsum > 0.0));
        atomicAdd(&wstats[0], steps);
        atomicAdd(&wstats[1], evaluated);
        atomicAdd(&wstats[2], skip_occ);
        atomicAdd(&wstats[3], skip_dist);
    }
    workgroupBarrier();
    if (lid.x == 0u) {
        let g = J.shape.z + 5u * (wid.y * nwg.x + wid.x);
        for (var k = 0u; k < 5u; k++) {
            atomicStore(&counters[g + k], atomicLoad(&wstats[k]));
        }
    }
}
