"""`cdpr-drake reproduce --record` keeps each run's Meshcat replay; without
it a reproduce records nothing."""

from cdpr_drake.cli import main
from tests.systems.meshcat_page import object_paths


def test_record_keeps_the_replays(tmp_path):
    argv = ["reproduce", "--experiments", "E1", "--duration", "0.2", "--jobs", "1"]
    out = tmp_path / "reproduce"
    assert main([*argv, "--record", "--out", str(out)]) == 0
    page = out / "E1" / "recording.html"
    paths = object_paths(page.read_text(encoding="utf-8"))
    assert "/cdpr/labels/C8" in paths and "/cdpr/platform/box" in paths
    plain = tmp_path / "plain"
    assert main([*argv, "--out", str(plain)]) == 0
    assert (plain / "E1" / "meta.json").exists()
    assert not list(plain.glob("*/recording.html"))
