"""`cdpr-drake diagram`: the picture of Fig. 4 from the built diagram, its
blocks left to right in the paper's order, the loggers only when asked for,
rendered to SVG by Graphviz (which CI installs) at a size that reads at a
page's width."""

import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET

import pytest

from analysis.block_diagram import FIG4_ROWS, graphviz_dot, write_diagram
from cdpr_drake.assembly.closed_loop import FIG4_BLOCKS, make_diagram
from cdpr_drake.cli import main
from cdpr_drake.model.scenario import load_scenario

# A page's text width, 6.5 in, in points; Fig. 4 scaled to it keeps the
# blocks' names at least this big.
PAGE_WIDTH_PT = 6.5 * 72
MIN_NAME_PT = 8.0
SVG = "{http://www.w3.org/2000/svg}"


@pytest.fixture(scope="module")
def e4():
    diagram, _ = make_diagram(load_scenario("E4"))
    return diagram


def node_labels(dot: str) -> list[str]:
    """The bold names of the boxes, in the order the text declares them."""
    names = re.findall(r"n\d+ \[label=<<B>(.*?)</B>", dot)
    return [n.replace("<BR/>", "") for n in names]


def test_every_block_of_fig4_and_no_logger_by_default(e4):
    dot = graphviz_dot(e4)
    names = node_labels(dot)
    assert set(FIG4_BLOCKS) <= set(names)
    # The log Multiplexer and its VectorLogSink, and the demultiplexer of
    # the winches' state, are not boxes; the exported ports are not drawn.
    # The RoomMonitor, not in the paper's figure, feeds only the logs.
    assert not {"log", "log_mux", "Winches_cable_length", "RoomMonitor"} & set(names)
    assert "output ports" not in dot
    with_loggers = graphviz_dot(e4, with_loggers=True)
    assert {"log", "log_mux", "RoomMonitor"} <= set(node_labels(with_loggers))
    assert "output ports" in with_loggers


def test_blocks_are_declared_in_the_papers_order(e4):
    names = node_labels(graphviz_dot(e4))
    order = [n for row in FIG4_ROWS for n in row if n in names]
    assert names == order
    assert names[0] == "Camera" and names[-1] == "VS+TCA"


def test_feedback_arrows_do_not_rank_the_blocks(e4):
    dot = graphviz_dot(e4)
    ids = {
        name.replace("<BR/>", ""): n
        for n, name in re.findall(r"(n\d+) \[label=<<B>(.*?)</B>", dot)
    }
    feedback = re.search(rf"{ids['CablePlant']} -> {ids['Camera']} \[(.*)\]", dot)
    assert feedback and "constraint=false" in feedback.group(1)
    forward = re.search(rf"{ids['Camera']} -> {ids['FeatureExtraction']} \[(.*)\]", dot)
    assert forward and "constraint=false" not in forward.group(1)


def needs_graphviz():
    """Skips without Graphviz's dot, except under CI (which installs it),
    where that fails."""
    if shutil.which("dot") is None:
        if os.environ.get("CI"):
            pytest.fail("Graphviz's dot is missing (.ci/run installs it)")
        pytest.skip("needs Graphviz's dot (apt-get install graphviz)")


def test_svg_is_rendered_and_reads_at_page_width(tmp_path, e4):
    needs_graphviz()
    svg = write_diagram(e4, tmp_path / "fig4.svg")
    root = ET.parse(svg).getroot()
    width_pt = float(root.get("width").removesuffix("pt"))
    texts = ["".join(t.itertext()) for t in root.iter(f"{SVG}text")]
    for name in ("Camera", "Feature", "Extraction", "CablePlant", "Tension"):
        assert name in texts, name
    assert "log_mux" not in texts
    sizes = [
        float(t.get("font-size"))
        for t in root.iter(f"{SVG}text")
        if t.get("font-weight") == "bold"
    ]
    assert min(sizes) * PAGE_WIDTH_PT / width_pt >= MIN_NAME_PT, width_pt


def test_cli_writes_dot_and_svg(tmp_path, capsys):
    assert main(["diagram", "--out", str(tmp_path / "a" / "fig4.dot")]) == 0
    dot = (tmp_path / "a" / "fig4.dot").read_text()
    assert "log_mux" not in dot
    assert main(["diagram", "--with-loggers", "--out", str(tmp_path / "f.dot")]) == 0
    assert "log_mux" in (tmp_path / "f.dot").read_text()
    if shutil.which("dot"):
        assert main(["diagram", "--out", str(tmp_path / "fig4.svg")]) == 0
        assert "<svg" in (tmp_path / "fig4.svg").read_text()
    assert main(["diagram", "--out", str(tmp_path / "fig4.jpeg")]) == 2
    assert "expected a .svg" in capsys.readouterr().err


def test_graphviz_accepts_the_text_of_every_variant(tmp_path):
    needs_graphviz()
    for overrides in (["tension_management=tda"], ["tension_management=none"]):
        diagram, _ = make_diagram(load_scenario("E4", overrides))
        for loggers in (False, True):
            r = subprocess.run(
                ["dot", "-Tsvg"],
                input=graphviz_dot(diagram, loggers).encode(),
                capture_output=True,
            )
            assert r.returncode == 0 and b"<svg" in r.stdout, r.stderr
