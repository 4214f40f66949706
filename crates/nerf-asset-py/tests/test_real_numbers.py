"""Array inputs must be real numbers. (Ctrl-C during long work: test_interrupt.py.)"""

import numpy as np
import pytest

import nerf_asset
from conftest import FIXTURES

ASSET = FIXTURES / "valid" / "random-small.gltf"


@pytest.mark.parametrize("bad", [
    np.ones((4, 3), dtype=bool),
    np.array([["1", "2", "3"]]),
    np.array([[1, 2, None]], dtype=object),
    [[True, False, True]],
    np.ones((2, 3), dtype=np.complex64),
], ids=["bool", "str", "object", "bool-list", "complex"])
def test_non_real_arrays_raise_type_error(bad):
    a = nerf_asset.open(ASSET)
    with pytest.raises(TypeError, match="points: expected real numbers"):
        a.query(bad, backend="cpu")
    with pytest.raises(TypeError, match="dirs: expected real numbers"):
        a.query(np.zeros((len(np.asarray(bad)), 3)), bad, backend="cpu")
    with pytest.raises(TypeError, match="image: expected real numbers"):
        nerf_asset.save_png("never-written.png", bad)


def test_int_and_float_arrays_convert():
    a = nerf_asset.open(ASSET)
    ints = a.query(np.zeros((2, 3), dtype=np.int64), backend="cpu")
    floats = a.query(np.zeros((2, 3), dtype=np.float64), backend="cpu")
    np.testing.assert_array_equal(ints["sigma"], floats["sigma"])
