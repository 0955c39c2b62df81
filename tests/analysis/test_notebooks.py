"""The notebooks run in Jupyter: each is executed by a real kernel (nbclient,
as `jupyter execute` does), in its own folder, on short runs, and every cell
tagged "figure" must show an image, which it does only if nothing the
notebook imports has picked a backend other than the kernel's inline one.
The executed notebooks are saved under the test's temporary folder."""

import re
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from analysis.reproduce import reproduce

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))

# A code cell that draws: it must be tagged "figure", so that the image
# count below covers it.
DRAWS = re.compile(r"plt\.(subplots|figure)\(|figures\.fig\d\(")


@pytest.fixture(scope="module")
def reproduce_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    # One short run, in this process: enough for every cell, and fast.
    reproduce(out, duration=1.2, experiments=("E4",), jobs=1)
    return out


def images(cell) -> int:
    return sum(
        "image/png" in output.get("data", {})
        for output in cell.get("outputs", [])
        if output["output_type"] in ("display_data", "execute_result")
    )


def test_the_notebooks_are_there():
    names = {p.name for p in NOTEBOOKS}
    assert {"reproduce.ipynb", "own_robot_and_law.ipynb"} <= names


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_executes_and_shows_its_figures(
    path, reproduce_dir, tmp_path, monkeypatch
):
    monkeypatch.setenv("CDPR_REPRODUCE_DIR", str(reproduce_dir))
    monkeypatch.setenv("CDPR_NOTEBOOK_DIR", str(tmp_path / "runs"))
    monkeypatch.setenv("CDPR_NOTEBOOK_DURATION", "1.0")
    # The kernel's own backend (inline), as a user's Jupyter has it.
    monkeypatch.delenv("MPLBACKEND", raising=False)
    nb = nbformat.read(path, as_version=4)
    code = [c for c in nb.cells if c.cell_type == "code"]
    figure_cells = [c for c in code if "figure" in c.metadata.get("tags", [])]
    untagged = [c.source for c in code if DRAWS.search(c.source)]
    untagged = [c for c in untagged if c not in [f.source for f in figure_cells]]
    assert figure_cells and not untagged, untagged
    client = NotebookClient(
        nb,
        kernel_name="python3",
        timeout=600,
        resources={"metadata": {"path": str(path.parent)}},
    )
    try:
        client.execute()
    finally:
        nbformat.write(nb, tmp_path / path.name)
    shown = [images(c) for c in figure_cells]
    assert all(n >= 1 for n in shown), (path.name, shown)
    # No other cell draws a figure that nobody counted.
    assert sum(images(c) for c in code) == sum(shown)
