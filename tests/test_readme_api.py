"""The Python API examples run: every ```python block of docs/api.md (the
README's Python API section) is executed, each in a fresh namespace, and
the signal table there lists every signal the diagrams export."""

import re
from pathlib import Path

import pytest

from cdpr_drake.assembly.closed_loop import SIGNALS
from cdpr_drake.assembly.tracking import TRACKING_SIGNALS

PAGE = Path(__file__).resolve().parents[1] / "docs" / "api.md"
BLOCK = re.compile(r"^```python\n(.*?)^```$", re.DOTALL | re.MULTILINE)


def python_blocks(text: str) -> list[str]:
    return BLOCK.findall(text)


def test_the_page_has_the_three_examples():
    assert len(python_blocks(PAGE.read_text())) >= 3


@pytest.mark.parametrize("index", range(len(python_blocks(PAGE.read_text()))))
def test_example_runs(index, capsys):
    code = python_blocks(PAGE.read_text())[index]
    exec(compile(code, f"{PAGE.name}, python block {index + 1}", "exec"), {})
    assert capsys.readouterr().out  # each example prints what it shows


def test_the_signal_table_lists_every_exported_signal():
    text = PAGE.read_text()
    for name in SIGNALS:
        assert f"| `{name}` |" in text, name
    for name in TRACKING_SIGNALS:
        assert f"`{name}`" in text, name
