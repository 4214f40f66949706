"""The README's Python example runs as written (from a scratch directory, fixtures found
under the repository) and writes the PNG it says."""

import os
import re

from conftest import ROOT, read_png


def test_readme_example(tmp_path, capsys):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    assert len([l for l in code.splitlines() if l.strip()]) <= 10
    code = code.replace('"fixtures/', f'"{ROOT}/fixtures/')
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(compile(code, "README.md", "exec"), {})
    finally:
        os.chdir(cwd)
    png = read_png(tmp_path / "two-spheres.png")
    assert png.shape == (256, 256, 3)
    out = capsys.readouterr().out
    assert "OUT_OF_RANGE" in out and "(256, 256, 4) float32" in out
