"""Every file in fixtures/invalid: open() raises ValidationError naming the file and the
field MANIFEST.json expects (or, for the hostile-but-loadable ones, loads with exactly the
expected warning), and validate() reports the same code at the same path."""

import json
import os

import pytest

import nerf_asset
from conftest import FIXTURES

INVALID = FIXTURES / "invalid"
MANIFEST = json.loads((INVALID / "MANIFEST.json").read_text())
REJECTED = MANIFEST["files"]
LOADABLE = MANIFEST["loadable"]


def test_manifest_covers_every_file():
    listed = {e["file"] for e in REJECTED + LOADABLE}
    on_disk = set(os.listdir(INVALID)) - {"MANIFEST.json"}
    assert on_disk == listed


@pytest.mark.parametrize("entry", REJECTED, ids=lambda e: e["file"])
def test_invalid_file_raises_validation_error(entry):
    path = INVALID / entry["file"]
    with pytest.raises(nerf_asset.ValidationError) as info:
        nerf_asset.open(path)
    e = info.value
    assert isinstance(e, nerf_asset.FormatError) and isinstance(e, nerf_asset.NerfAssetError)
    msg = str(e)
    assert str(path) in msg and e.file == str(path)
    codes = {(p["code"], p["path"]) for p in e.problems}
    assert (entry["code"], entry["path"]) in codes, f"{msg}\n{e.problems}"
    # The message names the field (the first error's; "file" for the file as a whole).
    assert e.field is not None and (e.field or "file") in msg
    if entry["path"]:
        assert any(p["path"] in msg for p in e.problems)
    reported = {(p["code"], p["path"]) for p in nerf_asset.validate(path) if p["severity"] == "error"}
    assert (entry["code"], entry["path"]) in reported


@pytest.mark.parametrize("entry", LOADABLE, ids=lambda e: e["file"])
def test_hostile_file_loads_with_its_warning(entry):
    asset = nerf_asset.open(INVALID / entry["file"])
    warnings = {(w["code"], w["path"]) for w in asset.warnings}
    if entry["code"] is None:
        assert warnings == set()
    else:
        assert (entry["code"], entry["path"]) in warnings


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(nerf_asset.FormatError, match="missing.gltf"):
        nerf_asset.open(tmp_path / "missing.gltf")
    with pytest.raises(nerf_asset.FormatError, match="is a directory"):
        nerf_asset.open(tmp_path)
    with pytest.raises(nerf_asset.FormatError, match="is a directory"):
        nerf_asset.validate(tmp_path)


def test_bad_conventions_and_node():
    path = FIXTURES / "valid" / "sphere.gltf"
    with pytest.raises(nerf_asset.ConventionsError, match="no_such_key"):
        nerf_asset.open(path, conventions={"no_such_key": 1})
    with pytest.raises(nerf_asset.FormatError, match="node 99"):
        nerf_asset.open(path, node=99)
