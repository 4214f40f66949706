import numpy as np, sys
sys.path.insert(0, __import__('os').path.dirname(__file__))
import indep
a = indep.make_asset()
rng = np.random.default_rng(1)
p = rng.uniform(-1, 1, (200, 3)).astype(np.float32)
d = rng.standard_normal((200, 3)).astype(np.float32); d /= np.linalg.norm(d, axis=1, keepdims=True)
s = indep.spatial(a, p)
sigma, c = indep.shade(a, p, d)
np.savetxt('/tmp/points.csv', p, delimiter=',', header='x,y,z', comments='')
np.savetxt('/tmp/dirs.csv', d, delimiter=',', header='x,y,z', comments='')
np.save('/tmp/ref_spatial.npy', s); np.save('/tmp/ref_color.npy', c); np.save('/tmp/ref_sigma.npy', sigma)
print(s[:2], c[:2])
