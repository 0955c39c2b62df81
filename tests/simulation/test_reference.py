"""E4 (geometric camera, default seed) against a stored reference: the
platform's pose, the true tensions and the cable lengths at 5 Hz, in
tests/data/e4_reference.json.

The tolerance is in two windows, because of how the closed loop treats a
last-bit change (what another machine's BLAS or libm does): measured by
perturbing E4's settled initial state by one to a thousand units in the last
place (24 runs), the difference stays below 1e-12 m and 1e-9 N up to
t ≈ 3.5 s; from there it grows about tenfold every 0.2 s and saturates, once
the loop pulls it back, at most at 8.2e-6 m in p_WP, 2.6e-5 in quat_WP,
0.056 N in tension_true and 3.1e-5 m in cable_length. So:

- up to t = 3 s: 1e-9 m, 1e-9 (quaternion), 1e-7 N, a thousand times above
  what a last-bit change gives there and still far below any change of the
  model, of the law or of the integrator's steps;
- from t = 3 s on: 5e-5 m, 1.5e-4, 0.3 N and 1.5e-4 m, five to six times
  above the largest last-bit difference measured. These still catch a 1 %
  change of the VS gain λ (it moves the pose by 1.4e-3 m) or of the TCA
  gain k_c (0.92 N in the tensions).

The convergence time may move by a control period or two with the
trajectory, hence its 0.08 s tolerance.

To write the reference again, after a change that is meant to change E4:
`python tests/simulation/test_reference.py --write`.
"""

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from cdpr_drake.model.scenario import load_scenario
from cdpr_drake.simulation.closed_loop import simulate

REFERENCE = Path(__file__).parents[1] / "data" / "e4_reference.json"
SIGNALS = ("p_WP", "quat_WP", "tension_true", "cable_length")
# Every 5th sample of the 25 Hz log: 5 Hz.
EVERY = 5
EARLY_UNTIL_S = 3.0
EARLY = {"p_WP": 1e-9, "quat_WP": 1e-9, "tension_true": 1e-7, "cable_length": 1e-9}
LATE = {"p_WP": 5e-5, "quat_WP": 1.5e-4, "tension_true": 0.3, "cable_length": 1.5e-4}
CONVERGENCE_S = 0.08


def e4_at_5_hz() -> tuple[dict, dict]:
    """(signals at 5 Hz, outcome) of E4, geometric camera, default seed."""
    scenario = load_scenario("E4", ["camera.mode=geometric", "record=false"])
    signals, outcome, _ = simulate(scenario)
    assert outcome["status"] == "ok", outcome["failure"]
    return {k: signals[k][::EVERY] for k in ("t", *SIGNALS)}, outcome


def write_reference() -> None:
    signals, outcome = e4_at_5_hz()
    lines = [
        '"what": "E4, geometric camera, default seed, sampled at 5 Hz"',
        f'"time_to_converge_s": {json.dumps(outcome["time_to_converge_s"])}',
    ]
    for k, v in signals.items():
        rows = ",\n  ".join(json.dumps(row) for row in np.asarray(v).tolist())
        lines.append(f'"{k}": [\n  {rows}\n]')
    # One sample a line, so that a change of the reference reads in a diff.
    REFERENCE.write_text("{\n" + ",\n".join(lines) + "\n}\n")


@pytest.fixture(scope="module")
def e4():
    return e4_at_5_hz()


@pytest.fixture(scope="module")
def reference():
    return json.loads(REFERENCE.read_text())


def test_e4_samples_at_the_reference_times(e4, reference):
    signals, _ = e4
    np.testing.assert_allclose(signals["t"], reference["t"], rtol=0, atol=1e-12)
    assert len(reference["t"]) == 51  # 10 s at 5 Hz


@pytest.mark.parametrize("name", SIGNALS)
def test_e4_stays_at_its_stored_reference(e4, reference, name):
    signals, _ = e4
    t = signals["t"]
    actual, expected = signals[name], np.asarray(reference[name])
    assert actual.shape == expected.shape
    early = t <= EARLY_UNTIL_S
    np.testing.assert_allclose(
        actual[early], expected[early], rtol=0, atol=EARLY[name], err_msg=name
    )
    np.testing.assert_allclose(
        actual[~early], expected[~early], rtol=0, atol=LATE[name], err_msg=name
    )


def test_e4_converges_when_the_reference_did(e4, reference):
    _, outcome = e4
    assert outcome["converged"]
    assert outcome["time_to_converge_s"] == pytest.approx(
        reference["time_to_converge_s"], abs=CONVERGENCE_S
    )


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        sys.exit(f"usage: python {sys.argv[0]} --write")
    write_reference()
    print(f"wrote {REFERENCE}")
