"""What a user sees of the replay from the command line: `run` leaves a
recording.html with the labels, the legend and the time readout, and says
nothing of Meshcat (no "Meshcat listening for connections" line) unless
--meshcat asks for a live view."""

import subprocess
import sys

from tests.systems.meshcat_page import object_paths


def test_run_records_quietly(tmp_path):
    out = tmp_path / "E1"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "cdpr_drake",
            "run",
            "E1",
            "--duration",
            "0.2",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert r.returncode == 0, r.stderr
    assert "Meshcat" not in r.stdout + r.stderr
    paths = object_paths((out / "recording.html").read_text(encoding="utf-8"))
    hud = "/Cameras/default/rotated/<object>/cdpr_hud"
    assert {"/cdpr/labels/C1", f"{hud}/legend", f"{hud}/time/panel"} <= paths
