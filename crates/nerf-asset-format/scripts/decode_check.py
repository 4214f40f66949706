"""Decodes an asset written by the crate with Python's base64 + zlib (gzip mode) + numpy and
compares every array with the bytes `examples/dump_arrays.rs` wrote beside it."""
import base64, zlib, json, sys, struct, os
import numpy as np
d = sys.argv[1]
dt = {'hash_grid': np.float16, 'density': np.uint8, 'distance_grid': np.uint8, 'mesh_verts': np.float16, 'mesh_faces': np.int32}
for fname in ['asset.gltf', 'asset.glb']:
    raw = open(os.path.join(d, fname), 'rb').read()
    if raw[:4] == b'glTF':
        n = struct.unpack('<I', raw[12:16])[0]
        raw = raw[20:20 + n]
    g = json.loads(raw)
    e = g['nodes'][0]['extensions']['ADOBE_nerf_asset']
    ok = 0
    for k, v in e.items():
        if not isinstance(v, str) or not v.startswith('data:'):
            continue
        b = base64.b64decode(v.split(',', 1)[1])
        t = dt.get(k, np.float32)
        if t is not np.float32:
            b = zlib.decompress(b, 31)  # gzip mode, a single member, like the reference importer
        arr = np.frombuffer(b, dtype=t)
        shape = e[k + '_shape']
        assert arr.size == int(np.prod(shape)), (k, arr.size, shape)
        exp = np.frombuffer(open(os.path.join(d, k + '.bin'), 'rb').read(), dtype=t)
        assert np.array_equal(arr.view(np.uint8), exp.view(np.uint8)), k
        ok += 1
    print(fname, 'identical arrays:', ok, 'keys:', len(e))
