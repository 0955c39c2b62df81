"""The package's layers, read from the source: every import (lazy ones inside
functions included) points down a layer or stays in its own, there is no
import cycle, and no `_private` name is imported from another module.

Layers, bottom to top: cdpr_drake.common, .model, .systems, .assembly,
.simulation; then analysis/ (studies, figures, reports); then the command
line (cdpr_drake.cli, .commands, .__main__), the one place that may import
analysis/ to dispatch reproduce, sweep and bench. diagrams/ scripts sit on
top of everything.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = (
    "cdpr_drake.common",
    "cdpr_drake.model",
    "cdpr_drake.systems",
    "cdpr_drake.assembly",
    "cdpr_drake.simulation",
    "analysis",
    "cdpr_drake.cli",
    "diagrams",
)
CLI_MODULES = ("cdpr_drake.cli", "cdpr_drake.commands", "cdpr_drake.__main__")


def layer_of(module: str) -> int | None:
    """The layer index of a module name, None for outside modules."""
    if module in CLI_MODULES or module.startswith("cdpr_drake.commands."):
        return LAYERS.index("cdpr_drake.cli")
    for i, prefix in enumerate(LAYERS):
        if module == prefix or module.startswith(prefix + "."):
            return i
    if module == "cdpr_drake":
        return -1  # the package's face, importable by everyone
    return None


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def source_files() -> list[Path]:
    files = []
    for top in ("cdpr_drake", "analysis", "diagrams"):
        files += sorted((ROOT / top).rglob("*.py"))
    return files


def imports(path: Path):
    """(imported module, names, line) of every import in a file, lazy ones
    included; relative imports resolved."""
    me = module_name(path)
    package = me if path.name == "__init__.py" else me.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name, (), node.lineno
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join([*base, module] if module else base)
            names = tuple(a.name for a in node.names)
            yield module, names, node.lineno
            # `from pkg import submodule` imports the submodule too
            for n in names:
                if is_module(f"{module}.{n}"):
                    yield f"{module}.{n}", (), node.lineno


def is_module(name: str) -> bool:
    path = ROOT / Path(*name.split("."))
    return path.with_suffix(".py").exists() or (path / "__init__.py").exists()


def graph() -> dict[str, set[str]]:
    edges = {}
    for path in source_files():
        me = module_name(path)
        edges.setdefault(me, set())
        for module, _, _ in imports(path):
            if layer_of(module) is not None and is_module(module) and module != me:
                edges[me].add(module)
    return edges


def upward_imports() -> list[str]:
    found = []
    for path in source_files():
        me = module_name(path)
        mine = layer_of(me)
        for module, _, line in imports(path):
            theirs = layer_of(module)
            if theirs is not None and mine is not None and theirs > mine:
                found.append(f"{path.relative_to(ROOT)}:{line} imports {module}")
    return found


def cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected component of more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in edges.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    sys.setrecursionlimit(10000)
    for v in list(edges):
        if v not in index:
            visit(v)
    return out


def private_imports() -> list[str]:
    found = []
    for path in source_files() + sorted((ROOT / "tests").rglob("*.py")):
        for module, names, line in imports(path):
            if layer_of(module) is None and not module.startswith("tests"):
                continue
            for n in names:
                if n.startswith("_") and not n.startswith("__"):
                    found.append(
                        f"{path.relative_to(ROOT)}:{line} imports {module}.{n}"
                    )
    return found


def test_every_module_is_in_a_layer():
    unplaced = [
        module_name(p) for p in source_files() if layer_of(module_name(p)) is None
    ]
    assert unplaced == []


def test_imports_point_down():
    assert upward_imports() == []


def test_no_import_cycles():
    assert cycles(graph()) == []


def test_no_private_names_imported_from_another_module():
    assert private_imports() == []


def test_the_checks_can_fail(tmp_path, monkeypatch):
    """The rules above find what they are meant to: an upward import, a cycle
    and a private import, written into a throwaway copy of two modules."""
    fake = tmp_path / "cdpr_drake"
    (fake / "model").mkdir(parents=True)
    (fake / "systems").mkdir()
    for d in (fake, fake / "model", fake / "systems"):
        (d / "__init__.py").write_text("")
    (fake / "model" / "a.py").write_text(
        "def f():\n    from cdpr_drake.systems.b import g\n"
    )
    (fake / "systems" / "b.py").write_text(
        "from cdpr_drake.model.a import f, _hidden\n"
    )
    monkeypatch.setattr(sys.modules[__name__], "ROOT", tmp_path)
    assert upward_imports() == ["cdpr_drake/model/a.py:2 imports cdpr_drake.systems.b"]
    assert cycles(graph()) == [["cdpr_drake.model.a", "cdpr_drake.systems.b"]]
    assert private_imports() == [
        "cdpr_drake/systems/b.py:1 imports cdpr_drake.model.a._hidden"
    ]


@pytest.mark.parametrize("module", ["cdpr_drake"])
def test_importing_the_package_imports_no_analysis(module):
    code = (
        f"import sys, {module}; "
        "bad = [m for m in sys.modules if m == 'analysis' or "
        "m.startswith('analysis.')]; print(bad); sys.exit(1 if bad else 0)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True
    )
    assert out.returncode == 0, out.stdout + out.stderr
