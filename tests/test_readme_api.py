"""The Python API examples run: every ```python block of the README's
"Python API" section and of docs/api.md is executed, each in a fresh
namespace, and docs/api.md's signal table lists every signal the diagrams
export."""

import re
from pathlib import Path

import pytest

from cdpr_drake.assembly.closed_loop import SIGNALS
from cdpr_drake.assembly.tracking import TRACKING_SIGNALS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGE = ROOT / "docs" / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.DOTALL | re.MULTILINE)


def readme_api_section() -> str:
    text = README.read_text()
    start = text.index("\n## Python API\n")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def python_blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def examples() -> list[tuple[str, str]]:
    return [("README.md", b) for b in python_blocks(readme_api_section())] + [
        ("docs/api.md", b) for b in python_blocks(PAGE.read_text())
    ]


def test_the_readme_has_the_three_examples():
    assert len(python_blocks(readme_api_section())) >= 3


@pytest.mark.parametrize("index", range(len(examples())))
def test_example_runs(index, capsys):
    where, code = examples()[index]
    exec(compile(code, f"{where}, python block {index + 1}", "exec"), {})
    assert capsys.readouterr().out  # each example prints what it shows


def test_the_signal_table_lists_every_exported_signal():
    text = PAGE.read_text()
    for name in SIGNALS:
        assert f"| `{name}` |" in text, name
    for name in TRACKING_SIGNALS:
        assert f"`{name}`" in text, name
