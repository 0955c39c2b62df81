"""Nothing but the command line picks a matplotlib backend: a module that
called matplotlib.use("Agg") at import would override Jupyter's inline
backend and leave a notebook's figure cells empty."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ALLOWED = {ROOT / "cdpr_drake" / "commands.py"}


def backend_calls(path: Path) -> list[int]:
    tree = ast.parse(path.read_text())
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "use"
        and isinstance(node.func.value, ast.Name)
        and node.func.value.id == "matplotlib"
    ]


def test_only_the_command_line_picks_a_backend():
    found = []
    for top in ("cdpr_drake", "analysis", "diagrams"):
        for path in sorted((ROOT / top).rglob("*.py")):
            if path not in ALLOWED:
                found += [f"{path.relative_to(ROOT)}:{n}" for n in backend_calls(path)]
    assert found == []


def test_the_check_sees_a_backend_call(tmp_path):
    probe = tmp_path / "probe.py"
    probe.write_text('import matplotlib\nmatplotlib.use("Agg")\n')
    assert backend_calls(probe) == [2]
