"""The notebooks run top to bottom and are stored without outputs."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_runs_and_is_stripped(path, monkeypatch, tmp_path):
    pytest.importorskip("matplotlib", reason="the notebooks plot with matplotlib (extra 'plot')")
    import matplotlib

    matplotlib.use("Agg")
    nb = json.loads(path.read_text())
    code = [c for c in nb["cells"] if c["cell_type"] == "code"]
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code), "strip outputs"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, cell in enumerate(code):
        src = "".join(cell["source"])
        exec(compile(src, f"{path.name}[cell {k}]", "exec"), namespace)  # noqa: S102
    import matplotlib.pyplot as plt

    plt.close("all")


def test_readme_python_examples_run(monkeypatch, tmp_path):
    import re

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", readme, re.S)
    assert blocks, "the README has Python examples"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, src in enumerate(blocks):  # later blocks build on earlier ones, as a reader would
        exec(compile(src, f"README.md[python block {k}]", "exec"), namespace)  # noqa: S102
