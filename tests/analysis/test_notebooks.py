"""The analysis notebooks run: each code cell is executed in order, in one
namespace, on a short reproduce output (no Jupyter needed: the notebooks are
plain nbformat-4 JSON and use no magics)."""

import json
from pathlib import Path

import matplotlib
import pytest

from analysis.reproduce import reproduce

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))


@pytest.fixture(scope="module")
def reproduce_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    # One short run, in this process: enough for every cell, and fast.
    reproduce(out, duration=1.2, experiments=("E4",), jobs=1)
    return out


def code_cells(path: Path) -> list[str]:
    nb = json.loads(path.read_text())
    assert nb["nbformat"] == 4
    return ["".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code"]


def test_there_is_a_notebook():
    assert any(p.name == "reproduce.ipynb" for p in NOTEBOOKS)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes(path, reproduce_dir, monkeypatch):
    monkeypatch.setenv("CDPR_REPRODUCE_DIR", str(reproduce_dir))
    monkeypatch.chdir(path.parent)
    namespace = {"__name__": "__main__"}
    try:
        for k, source in enumerate(code_cells(path)):
            try:
                exec(compile(source, f"{path.name}[cell {k}]", "exec"), namespace)
            except Exception as e:
                raise AssertionError(f"{path.name}, code cell {k} failed: {e!r}") from e
    finally:
        plt.close("all")
    assert set(namespace["runs"]) == {"E4"}
