"""Independent (numpy) writer + renderer of an ADOBE_nerf_asset, from FORMAT-SPEC + SEMANTICS only.
Used to cross-check nerf-asset as a new user would. Not part of the Rust code."""
import base64, gzip, json, struct, sys, zlib
import numpy as np

f32 = np.float32
PREFIX = "data:application/octet-stream;base64,"

def enc(arr, gz):
    b = arr.tobytes()
    if gz:
        b = gzip.compress(b)
    return PREFIX + base64.b64encode(b).decode()

# SEMANTICS [convention]s, names and values verbatim; these are the defaults.
DEFAULTS = {
    "bbox_order": "xyz",            # alt "xzy" (section 2)
    "weight_layout": "readme",      # alt "importer_transposed" (section 3)
    "warp": "bound",                # alt "bbox" (section 4)
    "grid_mode": "uniform_hash",    # alt "tcnn" (section 4)
    "feature_activation": "none",   # alt "sigmoid" (section 5)
    "dir_encoding": "sin3cos3",     # alt "interleaved" (section 6)
    "dir_pi": False,                # alt True (section 6)
    "color_mode": "additive",       # alt "logit_sum" ("deferred" is per pixel: not evaluated here) (section 7)
    "grid_order": "c",              # alt "f" (section 8)
    "grid_align": "node",           # alt "cell" (section 8)
}

def conventions(cv=None):
    out = dict(DEFAULTS)
    for k, v in (cv or {}).items():
        assert k in DEFAULTS, k
        out[k] = v
    return out

def _pack_formula(M):  # the spec's snippet inverted: M (d1, d2) -> stored (d1/4, d2/4, 4, 4)
    d1, d2 = M.shape
    t = M.reshape(d1 // 4, 4, d2 // 4, 4).transpose(0, 2, 1, 3)
    return np.ascontiguousarray(t).reshape(-1).astype(f32)

def _unpack_formula(stored, d1, d2):  # the spec's reshape_MLP_weights
    tmp = np.reshape(stored.astype(np.float32), (d1 // 4, d2 // 4, 4, 4))
    return np.transpose(tmp, (0, 2, 1, 3)).reshape(d1, d2)

def pack(W, layout="readme"):  # logical W[in][out] -> stored
    if layout == "readme":
        return _pack_formula(W)                       # d1 = n_in, d2 = n_out
    assert layout == "importer_transposed", layout
    return _pack_formula(np.ascontiguousarray(W.T))   # the formula on the transpose: d1 = n_out, d2 = n_in

def unpack(stored, n_in, n_out, layout="readme"):  # stored -> logical W[in][out]
    if layout == "readme":
        return _unpack_formula(stored, n_in, n_out)
    assert layout == "importer_transposed", layout
    return np.ascontiguousarray(_unpack_formula(stored, n_out, n_in).T)

P1, P2 = np.uint32(2654435761), np.uint32(805459861)
def hash_idx(v, T):
    v = v.astype(np.uint32)
    with np.errstate(over="ignore"):
        h = v[..., 0] ^ (v[..., 1] * P1) ^ (v[..., 2] * P2)
    return (h & np.uint32(T - 1)) if (T & (T - 1)) == 0 else (h % np.uint32(T))

class A:
    pass

def make_asset(seed=7):
    rng = np.random.default_rng(seed)
    a = A()
    a.cv = conventions()
    a.L, a.T, a.F = 2, 8192, 4
    a.res = [7, 24]
    table = (rng.standard_normal((a.L, a.T, a.F)) * 0.05).astype(np.float16)
    # level 0: feature 0 = 0.5 - |vertex position| (a ball), written at each vertex's hashed slot
    R = a.res[0]
    g = np.stack(np.meshgrid(np.arange(R + 1), np.arange(R + 1), np.arange(R + 1), indexing="ij"), -1).reshape(-1, 3)
    pos = g / R * 2 - 1
    idx = hash_idx(g, a.T)
    table[0, idx, 0] = (0.55 - np.linalg.norm(pos, axis=1)).astype(np.float16)
    table[0, idx, 1] = (pos[:, 2] * 0.5).astype(np.float16)
    a.table = table
    nin, h, nout = a.L * a.F, 16, 16
    W0 = (rng.standard_normal((nin, h)) * 0.3).astype(f32)
    W0[:, 0:2] = 0; W0[0, :] = 0; W0[0, 0] = 400.0; W0[0, 1] = -400.0   # relu pair carrying +/- feature 0
    b0 = np.zeros(h, f32); b0[2:] = rng.standard_normal(h - 2).astype(f32) * 0.1
    W1 = (rng.standard_normal((h, nout)) * 0.3).astype(f32)
    W1[0, :] = 0; W1[1, :] = 0
    W1[0, 0] = 1.0; W1[1, 0] = -1.0   # s0 = 40 * f0
    W1[2:, 0] = 0
    b1 = (rng.standard_normal(nout) * 0.2).astype(f32); b1[0] = 1.0
    a.sp = [(W0, b0), (W1, b1)]
    K = 4
    vin = (nout - 4) + 6 * K
    V0 = (rng.standard_normal((vin, 16)) * 0.3).astype(f32); c0 = (rng.standard_normal(16) * 0.1).astype(f32)
    V1 = (rng.standard_normal((16, 16)) * 0.3).astype(f32); c1 = (rng.standard_normal(16) * 0.1).astype(f32)
    V2 = (rng.standard_normal((16, 4)) * 0.3).astype(f32); c2 = np.array([-2, -2, -2, 0], f32)
    a.vd = [(V0, c0), (V1, c1), (V2, c2)]
    a.bmin = np.array([-1, -1, -1], f32); a.bmax = np.array([1, 1, 1], f32)
    a.sigma_threshold = f32(np.sqrt(25.0 / 3.0))
    a.warp_bound = f32(1.0)
    bake(a, (40, 40, 40), (12, 12, 12))
    return a

def bake(a, dshape, xshape):
    """Density and distance grids as the reference exporter bakes them (SEMANTICS 1 and 8), under a.cv
    (grid_align decides the node positions; grid_order only how write_gltf stores them)."""
    a.dshape, a.xshape = tuple(dshape), tuple(xshape)
    nodes = grid_nodes(a, a.dshape)
    s0 = np.concatenate([spatial(a, nodes[i:i + 65536])[:, 0] for i in range(0, len(nodes), 65536)])
    D = np.clip(s0, 0, None).astype(f32)
    a.density_max = f32(D.max()) if D.max() > 0 else f32(1)
    a.density = np.clip(D / a.density_max * f32(255), 0, 255).astype(np.uint8).reshape(a.dshape)
    a.q_tau = q_tau(a)
    # distance grid: exact Euclidean distance to the occupied density nodes (brute force, chunked)
    occ = nodes[(a.density.reshape(-1) >= a.q_tau)]
    xn = grid_nodes(a, a.xshape)
    h_diag = f32(np.linalg.norm(cell_spacing(a, a.dshape)))
    if len(occ):
        e = np.empty(len(xn), f32)
        for i in range(0, len(xn), 64):
            e[i:i + 64] = np.sqrt(((xn[i:i + 64, None, :] - occ[None, :, :]) ** 2).sum(-1).min(1))
        d = np.maximum(0, e - h_diag).astype(f32)
        a.distance_max = f32(d.max())
        a.distance = np.clip(np.sqrt(d / a.distance_max) * 255, 0, 255).astype(np.uint8).reshape(a.xshape) if a.distance_max > 0 else np.zeros(a.xshape, np.uint8)
    else:
        a.distance_max = f32(0); a.distance = np.zeros(a.xshape, np.uint8)
    return a

def q_tau(a):
    tau = np.log(a.sigma_threshold).astype(f32)
    for q in range(256):
        if f32(a.density_max * f32(q)) / f32(255) > tau:
            return q
    return 256

def grid_nodes(a, shape):  # node positions in C order of (i, j, k), per grid_align (section 8)
    ii = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), -1).reshape(-1, 3).astype(f32)
    N = np.array(shape, f32)
    if a.cv["grid_align"] == "node":
        return (a.bmin + ii / (N - 1) * (a.bmax - a.bmin)).astype(f32)
    assert a.cv["grid_align"] == "cell"
    return (a.bmin + (ii + f32(0.5)) / N * (a.bmax - a.bmin)).astype(f32)

def cell_spacing(a, shape):  # node spacing per axis (section 8 / 9)
    N = np.array(shape, f32)
    return (a.bmax - a.bmin) / ((N - 1) if a.cv["grid_align"] == "node" else N)

def store_grid(a, G):  # logical G[i, j, k] -> stored flat array, per grid_order
    if a.cv["grid_order"] == "c":
        return np.ascontiguousarray(G).reshape(-1)
    assert a.cv["grid_order"] == "f"
    return np.ascontiguousarray(G.transpose(2, 1, 0)).reshape(-1)   # (k * Ny + j) * Nx + i

def encode(a, p):
    p = p.astype(f32)
    if a.cv["warp"] == "bound":
        u = (p / a.warp_bound + f32(1)) / f32(2)
    else:
        assert a.cv["warp"] == "bbox"
        u = (p - a.bmin) / (a.bmax - a.bmin)
    u = np.clip(u, 0, 1).astype(f32)
    out = np.zeros((len(p), a.L * a.F), f32)
    for l in range(a.L):
        R = a.res[l]
        tcnn = a.cv["grid_mode"] == "tcnn"
        x = (u * f32(R - 1) + f32(0.5)).astype(f32) if tcnn else (u * f32(R)).astype(f32)
        dense = tcnn and R ** 3 <= a.T
        c = np.floor(x); w = (x - c).astype(f32); c = c.astype(np.uint32)
        acc = np.zeros((len(p), a.F), f32)
        for b in range(8):
            bits = np.array([b & 1, b >> 1 & 1, b >> 2 & 1], np.uint32)
            wt = np.ones(len(p), f32)
            for d in range(3):
                wt = wt * (w[:, d] if bits[d] else (1 - w[:, d]))
            v = c + bits
            if dense:
                vv = v.astype(np.int64)
                idx = (vv[:, 0] + vv[:, 1] * R + vv[:, 2] * R * R) % a.T
            else:
                idx = hash_idx(v, a.T)
            acc += wt[:, None] * a.table[l, idx, :].astype(f32)
        out[:, l * a.F:(l + 1) * a.F] = acc
    return out

def mlp(layers, h):
    for k, (W, b) in enumerate(layers):
        h = (h @ W + b).astype(f32)
        if k < len(layers) - 1:
            h = np.maximum(h, 0)
    return h

def spatial(a, p):
    return mlp(a.sp, encode(a, p))

def sigmoid(x):
    return (1 / (1 + np.exp(-x))).astype(f32)

def direnc(d, K=4, cv=None):
    cv = conventions(cv)
    out = []
    for k in range(K):
        s = d * f32(2 ** k)
        if cv["dir_pi"]:
            s = (s * f32(np.pi)).astype(f32)
        sn, cs = np.sin(s), np.cos(s)
        if cv["dir_encoding"] == "sin3cos3":   # sin x,y,z then cos x,y,z per k
            out += [sn, cs]
        else:
            assert cv["dir_encoding"] == "interleaved"   # sin x, cos x, sin y, cos y, sin z, cos z per k
            out += [np.stack([sn, cs], 2).reshape(len(d), 6)]
    return np.concatenate(out, axis=1).astype(f32)

def query(a, p, d):
    """Every query output of SEMANTICS 5-7 at points p, unit-normalized directions d (per-sample colour)."""
    s = spatial(a, p)
    sigma = np.exp(np.minimum(s[:, 0], f32(15))).astype(f32)
    diffuse = sigmoid(s[:, 1:4])
    feat = s[:, 4:] if a.cv["feature_activation"] == "none" else sigmoid(s[:, 4:])
    d = (d / np.linalg.norm(d, axis=1, keepdims=True)).astype(f32)
    K = getattr(a, "K", 4)
    v = mlp(a.vd, np.concatenate([feat, direnc(d, K, a.cv)], 1))
    spec = sigmoid(v[:, 0:3])
    if not getattr(a, "split", True):
        color = spec
    elif a.cv["color_mode"] == "additive":
        color = np.minimum(diffuse + spec, 1)
    else:
        assert a.cv["color_mode"] == "logit_sum", a.cv["color_mode"]
        color = sigmoid(s[:, 1:4] + v[:, 0:3])
    return {"s": s, "sigma": sigma, "diffuse": diffuse, "f": feat, "v": v, "color": color.astype(f32)}

def shade(a, p, d):
    q = query(a, p, d)
    return q["sigma"], q["color"]

def trilerp_q(a, grid, shape, p):
    N = np.array(shape, f32)
    r = (p - a.bmin) / (a.bmax - a.bmin)
    g = np.clip(r * (N - 1) if a.cv["grid_align"] == "node" else r * N - f32(0.5), 0, N - 1)
    i0 = np.floor(g).astype(int); i1 = np.minimum(i0 + 1, np.array(shape) - 1); fr = (g - i0).astype(f32)
    val = np.zeros(len(p), f32); qmax = np.zeros(len(p), int)
    for b in range(8):
        ix = [np.where((b >> d) & 1, i1[:, d], i0[:, d]) for d in range(3)]
        wt = np.ones(len(p), f32)
        for d in range(3):
            wt = wt * (fr[:, d] if (b >> d) & 1 else 1 - fr[:, d])
        q = grid[ix[0], ix[1], ix[2]]
        val += wt * (q.astype(f32) / f32(255))
        qmax = np.maximum(qmax, q)
    return val, qmax

def render(a, W=64, H=64, skip=True):
    r, e, az = np.radians(45.0), np.radians(315.0), None
    e, az = np.radians(45.0), np.radians(315.0)
    eye = np.array([2 * np.cos(e) * np.cos(az), 2 * np.cos(e) * np.sin(az), 2 * np.sin(e)], f32)
    fwd = -eye / np.linalg.norm(eye)
    right = np.cross(fwd, [0, 0, 1]); right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    th = np.tan(np.radians(50.0) / 2)
    py, px = np.mgrid[0:H, 0:W]
    x = (2 * (px + 0.5) / W - 1) * th * W / H
    y = (1 - 2 * (py + 0.5) / H) * th
    d = fwd[None, None] + x[..., None] * right + y[..., None] * up
    d = (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3).astype(f32)
    o = np.broadcast_to(eye, d.shape).astype(f32)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta = (a.bmin - o) / d; tb = (a.bmax - o) / d
    t0 = np.max(np.minimum(ta, tb), 1).astype(f32); t1 = np.min(np.maximum(ta, tb), 1).astype(f32)
    t0 = np.maximum(t0, 0)
    dt = f32(np.linalg.norm(a.bmax - a.bmin) / 1000)
    m = f32(np.linalg.norm(cell_spacing(a, a.xshape)))
    n = len(d)
    t = t0.copy(); Tr = np.ones(n, f32); C = np.zeros((n, 3), f32)
    active = t0 < t1
    while active.any():
        ids = np.nonzero(active)[0]
        p = (o[ids] + (t[ids] + dt / 2)[:, None] * d[ids]).astype(f32)
        todo = np.ones(len(ids), bool)
        if skip:
            dv, _ = trilerp_q(a, a.distance, a.xshape, p)
            s = (a.distance_max * dv * dv).astype(f32)
            jump = s > m + dt
            t[ids[jump]] = (t[ids[jump]] + (np.floor((s[jump] - m) / dt) * dt).astype(f32)).astype(f32)  # whole steps (SEMANTICS 9 as amended)
            todo &= ~jump
            _, qm = trilerp_q(a, a.density, a.dshape, p)
            occ = qm >= a.q_tau
            st = todo & ~occ
            t[ids[st]] = (t[ids[st]] + dt).astype(f32)
            todo &= occ
        ev = ids[todo]
        if len(ev):
            sigma, c = shade(a, p[todo], d[ev])
            alpha = (1 - np.exp(-sigma * dt)).astype(f32)
            w = Tr[ev] * alpha
            C[ev] += w[:, None] * c
            Tr[ev] = Tr[ev] * (1 - alpha)
            t[ev] = (t[ev] + dt).astype(f32)
        active = (t < t1) & (Tr >= f32(1 / 255))
    bg = np.ones(3, f32)
    img = np.clip(C + Tr[:, None] * bg, 0, 1)
    rgba = np.concatenate([img, (1 - Tr)[:, None]], 1).reshape(H, W, 4)
    return rgba

def stored_bbox(a, v):  # logical (x, y, z) -> stored vector, per bbox_order
    v = [float(f32(x)) for x in v]
    return v if a.cv["bbox_order"] == "xyz" else [v[0], v[2], v[1]]

def write_gltf(a, path):
    ext = {
        "hash_grid": enc(a.table, True), "hash_grid_shape": [a.L, a.T, a.F], "hash_grid_res": a.res,
    }
    for name, layers in (("spatial", a.sp), ("vdep", a.vd)):
        for k, (W, b) in enumerate(layers):
            stored = pack(W, a.cv["weight_layout"])
            assert np.array_equal(unpack(stored, W.shape[0], W.shape[1], a.cv["weight_layout"]), W)
            ext[f"{name}_mlp_l{k}_weight"] = enc(stored, False)
            ext[f"{name}_mlp_l{k}_weight_shape"] = [W.size]
            ext[f"{name}_mlp_l{k}_bias"] = enc(b, False)
            ext[f"{name}_mlp_l{k}_bias_shape"] = [b.size]
    ext.update({
        "distance_grid": enc(store_grid(a, a.distance), True), "distance_grid_shape": list(a.xshape), "distance_max": float(a.distance_max),
        "density": enc(store_grid(a, a.density), True), "density_shape": list(a.dshape), "density_max": float(a.density_max),
        "sigma_threshold": float(a.sigma_threshold), "model_type": "ngp", "version": "0.4",
        "bbox_min_xzy": stored_bbox(a, a.bmin), "bbox_max_xzy": stored_bbox(a, a.bmax),
        "camera_dist_minmax": [1.0, 4.0], "camera_dist": 2.0, "camera_elev_minmax": [0.0, 75.0], "camera_elev": 45.0,
        "camera_azim_minmax": [0.0, 360.0], "camera_azim": 315.0, "camera_lookat_xyz": [0.0, 0.0, 0.0],
        "background_color": [1.0, 1.0, 1.0], "exposure": 0.0, "gamma": 2.2, "color_temperature": 6500.0,
        "mesh_verts": enc(np.zeros((0, 3), np.float16), True), "mesh_verts_shape": [0, 3],
        "mesh_faces": enc(np.zeros((0, 3), np.int32), True), "mesh_faces_shape": [0, 3],
    })
    assert len(ext) == 49, len(ext)
    ext.update(getattr(a, "extra", {}))   # optional keys beyond the exporter's 49, when an asset sets them
    doc = {"asset": {"version": "2.0", "generator": "indep.py"}, "scene": 0, "scenes": [{"nodes": [0]}],
           "nodes": [{"name": "nerf", "extensions": {"ADOBE_nerf_asset": ext}}],
           "extensionsUsed": ["ADOBE_nerf_asset"], "extensionsRequired": ["ADOBE_nerf_asset"]}
    with open(path, "w") as f:
        json.dump(doc, f)

if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "/tmp/crosscheck-asset.gltf"
    a = make_asset()
    write_gltf(a, out)
    print("q_tau", a.q_tau, "density_max", a.density_max, "distance_max", a.distance_max, "occupied", int((a.density >= a.q_tau).sum()))
    for skip in (True, False):
        img = render(a, skip=skip)
        np.save(out.replace(".gltf", f"-render-{'skip' if skip else 'noskip'}.npy"), img)
        try:
            from PIL import Image
        except ImportError:
            Image = None
        if Image:
            Image.fromarray((np.round(img * 255)).astype(np.uint8)).save(out.replace(".gltf", f"-{'skip' if skip else 'noskip'}.png"))
    print("mean alpha", img[..., 3].mean())
