"""The CASPR table script on a folder holding the ACROBOT fixture: one row,
each column filled, and its Markdown."""

import shutil
from pathlib import Path

from analysis.caspr_table import markdown, model_folders, rows

DATA = Path(__file__).parents[1] / "data" / "caspr"


def test_model_folders_finds_each_bodies_file():
    names = [p.name for p in model_folders(DATA)]
    assert names == ["ACROBOT", "CAROCA", "CoGiRo", "NIST_ROBOCRANE"]


def test_one_row_per_cable_set_with_each_column(tmp_path):
    models = tmp_path / "models"
    shutil.copytree(DATA / "ACROBOT", models / "ACROBOT")
    (row,) = rows(models, tmp_path / "out", resolution=3)
    assert (row["model"], row["cable_set"], row["cables"]) == ("ACROBOT", "original", 8)
    assert row["plant_demo"]["status"] == "ok"
    assert row["workspace"]["status"] == "ok" and row["workspace"]["volume_m3"] > 0
    loop = row["closed_loop"]
    assert loop["status"] == "ok" and loop["converged"]
    assert loop["goal_error_m"] < 0.01
    text = markdown([row])
    assert text.count("\n") == 3
    assert "| ACROBOT | 8 | 1 | ok |" in text and "converges in" in text


def test_an_unreadable_model_is_a_row_saying_why(tmp_path):
    folder = tmp_path / "models" / "Bad"
    folder.mkdir(parents=True)
    (folder / "Bad_bodies.xml").write_text("<bodies_system/>")
    (folder / "Bad_cables.xml").write_text("<cables/>")
    (row,) = rows(tmp_path / "models", tmp_path / "out")
    assert row["read"].startswith("refused: ") and "<links>" in row["read"]
    assert "| Bad | | | refused: " in markdown([row])
