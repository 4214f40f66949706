"""Issue 3 cross-check under non-default conventions, against the `nerf-asset` CLI as a new user runs it.

1. query: for the default conventions and several alternatives (and a combination), write an asset
   independently (indep.py), evaluate every query output in numpy, run `nerf-asset query` with the
   same Conventions JSON and report the max |diff| per output.
2. calibrate: bake the density/distance grids in numpy under non-default combinations, run
   `nerf-asset calibrate --json` and check the winner is the baking combination with a clear margin.

Usage: python3 tools/crosscheck/conventions_check.py [--bin PATH] [--dir DIR] [--only query|calibrate]
Not run by CI (needs numpy). Exit status 1 when a check fails."""
import argparse, csv, json, os, subprocess, sys
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import indep  # noqa: E402

f32 = np.float32
CALIBRATED = ("grid_mode", "weight_layout", "warp", "grid_order", "grid_align")

QUERY_SETS = [
    ("default", {}),
    ("grid_mode=tcnn", {"grid_mode": "tcnn"}),
    ("weight_layout=importer_transposed", {"weight_layout": "importer_transposed"}),
    ("warp=bbox", {"warp": "bbox"}),
    ("warp=bbox+bbox_order=xzy", {"warp": "bbox", "bbox_order": "xzy"}, {"warp": "bbox"}),
    ("feature_activation=sigmoid", {"feature_activation": "sigmoid"}),
    ("dir_encoding=interleaved", {"dir_encoding": "interleaved"}),
    ("dir_pi=true", {"dir_pi": True}),
    ("color_mode=logit_sum", {"color_mode": "logit_sum"}),
    # an asset field, not a convention: colour = spec whatever color_mode says (SEMANTICS 7)
    ("split_diffuse_vdep=false asset, logit_sum", {"color_mode": "logit_sum"}, {}, {"split_diffuse_vdep": False}),
    ("combination", {"grid_mode": "tcnn", "weight_layout": "importer_transposed", "warp": "bbox",
                     "bbox_order": "xzy", "feature_activation": "sigmoid", "dir_encoding": "interleaved",
                     "dir_pi": True, "color_mode": "logit_sum", "grid_order": "f", "grid_align": "cell"}),
]

CALIB_SETS = [
    ("default", {}),
    ("all five alternatives", {"grid_mode": "tcnn", "weight_layout": "importer_transposed", "warp": "bbox",
                               "grid_order": "f", "grid_align": "cell"}),
    ("tcnn + f", {"grid_mode": "tcnn", "grid_order": "f"}),
    ("importer_transposed + bbox + cell", {"weight_layout": "importer_transposed", "warp": "bbox",
                                           "grid_align": "cell"}),
]


def make_conv_asset(cv, seed=11, dshape=(32, 24, 20), xshape=(8, 8, 8)):
    """A random asset with non-default shapes (4 levels, T = 4096, hidden 24/16) whose every stage
    matters: levels 0-1 are dense under tcnn (R^3 <= T), 2-3 hashed; a non-cubic bbox inside the warp
    bound so warp bound/bbox differ; non-cubic grids so grid_order c/f differ."""
    rng = np.random.default_rng(seed)
    a = indep.A()
    a.cv = indep.conventions(cv)
    a.L, a.T, a.F = 4, 4096, 4
    a.res = [6, 15, 33, 70]
    a.table = rng.uniform(-1, 1, (a.L, a.T, a.F)).astype(np.float16)
    nin = a.L * a.F
    W0 = (rng.standard_normal((nin, 24)) / np.sqrt(nin) * 1.5).astype(f32)
    b0 = (rng.standard_normal(24) * 0.2).astype(f32)
    W1 = (rng.standard_normal((24, 16)) / np.sqrt(24) * 1.5).astype(f32)
    b1 = (rng.standard_normal(16) * 0.2).astype(f32)
    W1[:, 0] *= 4.0   # s0 of a few units either side of 0: half the density nodes empty
    b1[0] = -0.5
    a.sp = [(W0, b0), (W1, b1)]
    a.K = 4
    vin = 12 + 6 * a.K
    V0 = (rng.standard_normal((vin, 16)) / np.sqrt(vin) * 1.5).astype(f32); c0 = (rng.standard_normal(16) * 0.1).astype(f32)
    V1 = (rng.standard_normal((16, 16)) / 4 * 1.5).astype(f32); c1 = (rng.standard_normal(16) * 0.1).astype(f32)
    V2 = (rng.standard_normal((16, 4)) / 4 * 1.5).astype(f32); c2 = np.array([-1, -1, -1, 0], f32)
    a.vd = [(V0, c0), (V1, c1), (V2, c2)]
    a.bmin = np.array([-0.9, -0.7, -0.5], f32)
    a.bmax = np.array([0.8, 0.6, 0.9], f32)
    a.sigma_threshold = f32(np.sqrt(25.0 / 3.0))
    a.warp_bound = f32(1.0)
    indep.bake(a, dshape, xshape)
    return a


BACKEND = []   # extra CLI args, e.g. ["--backend", "wgpu"]; empty: the CLI's default (auto)


def run(cmd):
    if cmd[1] in ("query", "calibrate", "bake"):
        cmd = cmd + BACKEND
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stdout}\n{r.stderr}")
    return r


def read_query_csv(path):
    with open(path) as f:
        rows = list(csv.reader(f))
    head = rows[0]
    data = np.array(rows[1:], dtype=np.float64)
    col = {h: data[:, i] for i, h in enumerate(head)}
    def block(prefix, n):
        return np.stack([col[f"{prefix}{i}"] for i in range(n)], 1)
    return {
        "s": block("s", 16), "sigma": col["sigma"],
        "diffuse": np.stack([col["diffuse_r"], col["diffuse_g"], col["diffuse_b"]], 1),
        "f": block("f", 12), "v": block("v", 4),
        "color": np.stack([col["color_r"], col["color_g"], col["color_b"]], 1),
    }, head


def query_points(seed=5, n=600, bmin=(-0.9, -0.7, -0.5), bmax=(0.8, 0.6, 0.9)):
    rng = np.random.default_rng(seed)
    p = rng.uniform(bmin, bmax, (n, 3)).astype(f32)
    p[: n // 4] = rng.uniform(-1.1, 1.1, (n // 4, 3))   # a quarter anywhere, some outside bbox and warp bound: clamping
    d = rng.standard_normal((n, 3)).astype(f32)
    d *= rng.uniform(0.5, 3.0, (n, 1)).astype(f32)   # not unit: the CLI must normalize (SEMANTICS 6)
    return p, d


def check_query(bin_, wd):
    p, d = query_points()
    pcsv, dcsv = os.path.join(wd, "points.csv"), os.path.join(wd, "dirs.csv")
    np.savetxt(pcsv, p, delimiter=",", header="x,y,z", comments="", fmt="%.9g")
    np.savetxt(dcsv, d, delimiter=",", header="x,y,z", comments="", fmt="%.9g")
    p = np.loadtxt(pcsv, delimiter=",", skiprows=1).astype(f32)   # exactly what the CLI reads
    d = np.loadtxt(dcsv, delimiter=",", skiprows=1).astype(f32)
    ok = True
    results = []
    for name, cv, *rest in QUERY_SETS:
        contrast = rest[0] if rest else {}
        extra = rest[1] if len(rest) > 1 else {}
        a = make_conv_asset(cv)
        a.extra = extra
        a.split = extra.get("split_diffuse_vdep", True)
        tag = name.replace("=", "-").replace("+", "_")
        path = os.path.join(wd, f"q-{tag}.gltf")
        indep.write_gltf(a, path)
        cj = os.path.join(wd, f"q-{tag}.json")
        json.dump(cv, open(cj, "w"))
        ref = indep.query(a, p, d)
        out = os.path.join(wd, f"q-{tag}.csv")
        r = run([bin_, "query", path, "--points", pcsv, "--dirs", dcsv, "--out", out, "--conventions", cj, "--force"])
        got, _ = read_query_csv(out)
        # the same file queried without the alternative under test: shows it matters
        out0 = os.path.join(wd, f"q-{tag}-contrast.csv")
        c0 = os.path.join(wd, f"q-{tag}-contrast.json")
        json.dump(contrast, open(c0, "w"))
        run([bin_, "query", path, "--points", pcsv, "--dirs", dcsv, "--out", out0, "--conventions", c0, "--force"])
        got0, _ = read_query_csv(out0)
        row = {"name": name, "backend": r.stdout.strip().split(" on ")[-1]}
        if not results:
            print("query backend:", row["backend"])
        for k in ("s", "sigma", "diffuse", "f", "v", "color"):
            x = ref[k].astype(np.float64); y = got[k]
            diff = np.abs(x - y)
            row[k] = float(diff.max())
            row[k + "_rel"] = float((diff / (1e-4 + np.abs(x))).max())   # section 14 form: <= 1e-4 + 1e-4|x| <=> rel <= 1e-4 (approx)
            row[k + "_vs_default"] = float(np.abs(got0[k] - y).max())
        row["within"] = row["s"] <= 1e-4 and row["v"] <= 1e-4 and row["diffuse"] <= 1e-4 and row["f"] <= 1e-4 and row["color"] <= 1e-4 \
            and row["sigma_rel"] <= 1e-4 * 2
        ok &= row["within"]
        results.append(row)
        print(f"{name:42s} max|diff| s {row['s']:.2e} v {row['v']:.2e} sigma {row['sigma']:.2e} (rel {row['sigma_rel']:.1e}) "
              f"diffuse {row['diffuse']:.2e} f {row['f']:.2e} color {row['color']:.2e} | same file, contrast: "
              f"s {row['s_vs_default']:.2g} v {row['v_vs_default']:.2g} color {row['color_vs_default']:.2g} "
              f"(contrast {json.dumps(contrast)}) {'OK' if row['within'] else 'FAIL'}", flush=True)
    return ok, results


def read_ext(path):
    return json.load(open(path))["nodes"][0]["extensions"]["ADOBE_nerf_asset"]


def decode_u8(ext, key):
    import base64, gzip, zlib
    b = base64.b64decode(ext[key].split(",", 1)[1])
    if b[:2] == b"\x1f\x8b":
        b = gzip.decompress(b)
    elif len(b) != int(np.prod(ext[key + "_shape"] if key != "density" else ext["density_shape"])):
        b = zlib.decompress(b)
    return np.frombuffer(b, np.uint8)


def compare_bake(bin_, wd, tag, path, cv, a):
    """`nerf-asset bake` of my asset under the same conventions vs my numpy bake (stored bytes)."""
    cj = os.path.join(wd, tag + "-conv.json")
    json.dump(cv, open(cj, "w"))
    out = os.path.join(wd, tag + "-rebaked.gltf")
    run([bin_, "bake", path, "-o", out, "--conventions", cj, "--force"])
    e0, e1 = read_ext(path), read_ext(out)
    d0, d1 = decode_u8(e0, "density"), decode_u8(e1, "density")
    x0, x1 = decode_u8(e0, "distance_grid"), decode_u8(e1, "distance_grid")
    dd = np.abs(d0.astype(int) - d1.astype(int)); xd = np.abs(x0.astype(int) - x1.astype(int))
    return {"density_max": (e0["density_max"], e1["density_max"]), "distance_max": (e0["distance_max"], e1["distance_max"]),
            "density_diff_nodes": int((dd > 0).sum()), "density_max_lsb": int(dd.max()), "n": dd.size,
            "distance_diff_nodes": int((xd > 0).sum()), "distance_max_lsb": int(xd.max()), "nx": xd.size}


def all_combinations():
    out = []
    for gm in ("uniform_hash", "tcnn"):
        for wl in ("readme", "importer_transposed"):
            for wp in ("bound", "bbox"):
                for go in ("c", "f"):
                    for ga in ("node", "cell"):
                        out.append({"grid_mode": gm, "weight_layout": wl, "warp": wp, "grid_order": go, "grid_align": ga})
    return out


def numpy_statistic(a, stored_q, flat, combo):
    """SEMANTICS 8 consistency (in quantization steps) of the stored grid read under `combo`, at the
    stored flat indices `flat`: an independent figure to compare with calibrate's."""
    b = indep.A()
    b.__dict__.update(a.__dict__)
    b.cv = dict(a.cv); b.cv.update(combo)
    # the stored weight bytes, read under the combination's layout
    b.sp = [(indep.unpack(indep.pack(W, a.cv["weight_layout"]), W.shape[0], W.shape[1], combo["weight_layout"]), bb) for W, bb in a.sp]
    Nx, Ny, Nz = a.dshape
    if combo["grid_order"] == "c":
        ijk = np.stack([flat // (Ny * Nz), flat // Nz % Ny, flat % Nz], 1)
    else:
        ijk = np.stack([flat % Nx, flat // Nx % Ny, flat // (Nx * Ny)], 1)
    N = np.array(a.dshape, f32)
    ii = ijk.astype(f32)
    pos = (a.bmin + ii / (N - 1) * (a.bmax - a.bmin)) if combo["grid_align"] == "node" else (a.bmin + (ii + f32(0.5)) / N * (a.bmax - a.bmin))
    s0 = indep.spatial(b, pos.astype(f32))[:, 0]
    D = a.density_max * stored_q[flat].astype(f32) / f32(255)
    return np.abs(np.clip(s0, 0, a.density_max) - D) / (a.density_max / f32(255))


def check_calibrate(bin_, wd):
    ok = True
    results = []
    combos = all_combinations()
    for name, cv in CALIB_SETS:
        a = make_conv_asset(cv, seed=23, dshape=(64, 48, 40), xshape=(16, 12, 10))
        tag = "c-" + name.replace(" ", "").replace("+", "_")
        path = os.path.join(wd, tag + ".gltf")
        indep.write_gltf(a, path)
        stored_q = indep.store_grid(a, a.density)
        nq = int((stored_q > 0).sum())
        r = run([bin_, "calibrate", path, "--json"])
        rep = json.loads(r.stdout)
        rows = rep["rows"]
        baked = {k: a.cv[k] for k in CALIBRATED}
        win = rows[0]
        winners = [x for x in rows if x["group"] == win["group"]]
        others = [x for x in rows if x["group"] != win["group"]]
        runner = others[0]
        pos = lambda x: x["report"]["positive"]
        good = (win["combination"] == baked and len(winners) == 1 and pos(win)["mean"] < 1 and pos(runner)["mean"] > 3
                and win["report"]["consistent"] and not any(x["report"]["consistent"] for x in others))
        # independent statistic: my own seeded sample of q > 0 stored nodes, every combination
        rng = np.random.default_rng(3)
        flat = rng.choice(np.nonzero(stored_q > 0)[0], 2048, replace=False)
        mine = {}
        for c in combos:
            e = numpy_statistic(a, stored_q, flat, c)
            mine["/".join(c[k] for k in CALIBRATED)] = (float(e.mean()), float(np.percentile(e, 99)))
        my_rank = sorted(mine, key=lambda k: mine[k])
        theirs = {x["label"]: pos(x)["mean"] for x in rows}
        gap = max(abs(mine[k][0] - theirs[k]) for k in mine)
        good &= my_rank[0] == win["label"]
        bk = compare_bake(bin_, wd, tag, path, cv, a)
        bake_ok = bk["density_max_lsb"] <= 1 and bk["density_diff_nodes"] <= 0.001 * bk["n"]
        good &= bake_ok
        ok &= good
        results.append((name, baked, win, runner, mine, gap))
        print(f"== bake {name} {json.dumps(baked)}: {nq}/{a.density.size} stored q>0, density_max {a.density_max:.4g}, "
              f"{len(rows)} combinations in {len(set(x['group'] for x in rows))} groups", flush=True)
        print(f"   winner   {win['label']:45s} q>0 mean {pos(win)['mean']:.3f} p99 {pos(win)['p99']:.3f} "
              f"q=0 below_one {win['report']['zero']['below_one']:.4f} consistent {win['report']['consistent']}")
        print(f"   runner-up {runner['label']:44s} q>0 mean {pos(runner)['mean']:.3f} p99 {pos(runner)['p99']:.3f}")
        print(f"   numpy statistic (own sample of 2048 q>0 nodes): winner {my_rank[0]} mean {mine[my_rank[0]][0]:.3f}, "
              f"runner-up {my_rank[1]} mean {mine[my_rank[1]][0]:.3f}; max |numpy mean - calibrate mean| over the 32 "
              f"combinations {gap:.2f} steps", flush=True)
        print(f"   nerf-asset bake --conventions of the same file vs my bake: density {bk['density_diff_nodes']}/{bk['n']} nodes "
              f"differ (max {bk['density_max_lsb']} LSB), density_max {bk['density_max'][0]} vs {bk['density_max'][1]}; distance "
              f"{bk['distance_diff_nodes']}/{bk['nx']} nodes differ (max {bk['distance_max_lsb']} LSB), distance_max "
              f"{bk['distance_max'][0]} vs {bk['distance_max'][1]}  {'OK' if good else 'FAIL'}", flush=True)
    return ok, results


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default="/work/main/target/release/nerf-asset")
    ap.add_argument("--dir", default="/tmp/crosscheck-conventions")
    ap.add_argument("--only", choices=["query", "calibrate"])
    ap.add_argument("--backend", help="passed to the CLI (default: its own default, auto)")
    args = ap.parse_args()
    if args.backend:
        BACKEND.extend(["--backend", args.backend])
    os.makedirs(args.dir, exist_ok=True)
    ok = True
    if args.only in (None, "query"):
        ok &= check_query(args.bin, args.dir)[0]
    if args.only in (None, "calibrate"):
        ok &= check_calibrate(args.bin, args.dir)[0]
    print("ALL OK" if ok else "SOME CHECK FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
