"""nerf_asset.pyi matches the module: every function and Asset method has the stub's
parameters (names, kinds, defaults), every property is in it, and what each returns on a
fixture conforms to the stub's return annotation."""

import ast
import importlib.util
import inspect
import typing
from importlib.machinery import SourceFileLoader
from pathlib import Path

import numpy as np
import pytest

import nerf_asset
from conftest import FIXTURES, ROOT

PYI = ROOT / "crates" / "nerf-asset-py" / "nerf_asset.pyi"


def load_stub():
    loader = SourceFileLoader("nerf_asset_stub", str(PYI))
    spec = importlib.util.spec_from_loader("nerf_asset_stub", loader)
    mod = importlib.util.module_from_spec(spec)
    loader.exec_module(mod)
    return mod


STUB = load_stub()


def stub_defs():
    """(owner, name, [ast.FunctionDef]) for module functions and Asset's methods; overloads
    together."""
    tree = ast.parse(PYI.read_text())
    out = {}
    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out.setdefault((None, node.name), []).append(node)
        if isinstance(node, ast.ClassDef) and node.name == "Asset":
            for f in node.body:
                if isinstance(f, ast.FunctionDef) and not any(
                        isinstance(d, ast.Name) and d.id == "property" for d in f.decorator_list):
                    out.setdefault(("Asset", f.name), []).append(f)
    return out


def stub_params(f):
    """[(name, kind, default or inspect._empty)] of a stub def, self dropped."""
    a = f.args
    pos = a.posonlyargs + a.args
    defaults = [inspect.Parameter.empty] * (len(pos) - len(a.defaults)) + [
        ast.literal_eval(d) for d in a.defaults]
    params = [(p.arg, inspect.Parameter.POSITIONAL_OR_KEYWORD, d) for p, d in zip(pos, defaults)]
    params += [(p.arg, inspect.Parameter.KEYWORD_ONLY,
                inspect.Parameter.empty if d is None else ast.literal_eval(d))
               for p, d in zip(a.kwonlyargs, a.kw_defaults)]
    return [p for p in params if p[0] != "self"]


def runtime_params(obj):
    return [(p.name, p.kind, p.default) for p in inspect.signature(obj).parameters.values()
            if p.name != "self"]


@pytest.mark.parametrize("key", sorted(stub_defs(), key=str), ids=lambda k: ".".join(filter(None, k)))
def test_signatures_match_the_stub(key):
    owner, name = key
    obj = getattr(nerf_asset.Asset if owner else nerf_asset, name)
    ours = runtime_params(obj)
    # Overloads differ only in what a default narrows (render's depth): one of them must
    # match exactly, defaults included.
    variants = [stub_params(f) for f in stub_defs()[key]]
    assert ours in variants, f"{name}: runtime {ours}\nstub {variants}"


def test_every_public_name_is_in_the_stub():
    stubbed = {n for (o, n) in stub_defs() if o is None}
    funcs = {n for n, v in vars(nerf_asset).items() if callable(v) and not isinstance(v, type)
             and not n.startswith("_")}
    assert funcs == stubbed
    methods = {n for (o, n) in stub_defs() if o == "Asset"}
    props = {n for n, v in vars(STUB.Asset).items() if isinstance(v, property)}
    runtime = {n for n in dir(nerf_asset.Asset) if not n.startswith("_")}
    assert runtime == methods | props
    classes = {n for n, v in vars(nerf_asset).items() if isinstance(v, type)}
    assert classes == {n for n, v in vars(STUB).items() if isinstance(v, type)
                       and v.__module__ == "nerf_asset_stub"}


def conforms(value, hint):
    """Whether value fits the annotation `hint` (the subset of typing the stub uses)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is typing.Any:
        return True
    if hint is None or hint is type(None):
        return value is None
    if origin is typing.Union:
        return any(conforms(value, a) for a in args)
    if origin is typing.Literal:
        return value in args
    if origin is np.ndarray:
        want = typing.get_args(args[1])[0] if len(args) > 1 else typing.Any
        return isinstance(value, np.ndarray) and (want is typing.Any or value.dtype == want)
    if origin in (dict, typing.Dict):
        return isinstance(value, dict) and all(
            conforms(k, args[0]) and conforms(v, args[1]) for k, v in value.items())
    if origin in (list, typing.List):
        return isinstance(value, list) and all(conforms(v, args[0]) for v in value)
    if origin in (tuple, typing.Tuple):
        return isinstance(value, tuple) and len(value) == len(args) and all(
            conforms(v, a) for v, a in zip(value, args))
    if hint is STUB.Asset:
        return isinstance(value, nerf_asset.Asset)
    return isinstance(value, hint)


def returns(func, owner, name):
    """The stub's return annotations of `func` (every overload's). An overloaded name binds
    typing's `_overload_dummy`, which `get_overloads` cannot look up: read those from the
    stub's source instead."""
    if func.__name__ == "_overload_dummy":
        return [eval(ast.unparse(d.returns), vars(STUB)) for d in stub_defs()[(owner, name)]]
    return [typing.get_type_hints(func, vars(STUB))["return"]]


def test_return_values_match_the_stub(tmp_path):
    path = FIXTURES / "valid" / "all-optional.gltf"
    a = nerf_asset.open(path)
    pts = np.zeros((3, 3), np.float32)
    calls = {
        ("Asset", "path"): lambda: a.path,
        ("Asset", "node"): lambda: a.node,
        ("Asset", "info"): lambda: a.info,
        ("Asset", "warnings"): lambda: a.warnings,
        ("Asset", "conventions"): lambda: a.conventions,
        ("Asset", "fit_report"): lambda: a.fit_report,
        ("Asset", "query"): lambda: a.query(pts, pts + 1, backend="cpu"),
        ("Asset", "render"): lambda: a.render(8, 6, backend="cpu"),
        ("Asset", "render depth"): lambda: a.render(8, 6, depth=True, backend="cpu"),
        ("Asset", "bake"): lambda: a.bake(density_shape=8, distance_shape=8, backend="cpu"),
        ("Asset", "calibrate"): lambda: a.calibrate(samples=64, backend="cpu"),
        ("Asset", "mesh"): lambda: a.mesh(),
        ("Asset", "turntable"): lambda: a.turntable(tmp_path / "t.gif", 2, width=8, height=8,
                                                     backend="cpu"),
        ("Asset", "save"): lambda: a.save(tmp_path / "a.gltf"),
        ("Asset", "backend_kind"): lambda: a.backend_kind("cpu"),
        (None, "open"): lambda: nerf_asset.open(path),
        (None, "validate"): lambda: nerf_asset.validate(path),
        (None, "adapters"): lambda: nerf_asset.adapters(),
        (None, "save_png"): lambda: nerf_asset.save_png(tmp_path / "p.png", np.zeros((2, 2))),
    }
    for (owner, name), call in calls.items():
        name = name.split()[0]
        stub = getattr(STUB.Asset if owner else STUB, name)
        func = stub.fget if isinstance(stub, property) else stub
        value = call()
        hints = returns(func, owner, name)
        assert any(conforms(value, h) for h in hints), f"{name} returned {value!r:.200}, stub says {hints}"
    # Path-typed values are pathlib.Path, as the stub says.
    assert isinstance(a.path, Path)
