"""A physics check of any finished run, from its run directory alone.

`check_physics(run_dir)` rebuilds the true robot from meta.json (the robot
block, as built) and reads the logged states, winch lengths and tensions;
`cdpr-drake check-physics RUN_DIR` prints its report and exits 1 when a
check fails. Three checks, each with its number and its limit:

- no cable pushes: every logged tension (at B_i, and at the winch where
  logged) is ≥ 0, to rounding;
- static balance at rest: wherever the platform is at rest (slow, its
  velocities not changing, no swing at its turning point, and so for
  REST_WINDOW logged samples either side), the cables' static forces,
  recomputed by the plant's own law at the logged pose and lengths at zero
  velocity (a slow platform still works its dampers), hold its weight: the
  net force and the net torque about the centre of mass are below
  BALANCE_FRACTION of m g (torques over m g times the anchor points' largest
  distance from the centre of mass, the lever the cables act with);
- the plant creates no energy: at every logged state, along the plant's own
  motion at the logged lengths held fixed, the platform's kinetic and
  gravitational energy plus the cables' potential (CablePlant.energy) do
  not rise (a central difference over ±ENERGY_STEP_S), beyond
  ENERGY_FRACTION of the kinetic power there plus ENERGY_FLOOR_W: the
  cables' forces derive from their potential and the damping only takes.
  What the winches put in, ∂E/∂l · l̇, is the rest of the energy's change.

A cable that a cable_break fault broke is infinitely long from its time on
(the plant's view of it), and takes no work.
"""

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.simulation.metrics import robot_from_meta
from cdpr_drake.simulation.run_dir import read_run
from cdpr_drake.systems.plant import CablePlant, pose_from_state

# Rest: slower than these, with velocities changing slower than the
# accelerations below (finite differences of the logs).
REST_SPEED_M_PER_S = 1e-3
REST_RATE_RAD_PER_S = 1e-2
REST_ACCEL_M_PER_S2 = 1e-2
REST_ANGULAR_ACCEL_RAD_PER_S2 = 5e-2
# ... for this many logged samples on either side.
REST_WINDOW = 2
# Balance at rest, as a fraction of the platform's weight.
BALANCE_FRACTION = 0.01
# The energy's rate along the plant's motion at fixed lengths: the central
# difference's step, and what it may reach (a fraction of the kinetic power,
# plus a floor for the catenary's Newton tolerance).
ENERGY_STEP_S = 1e-4
ENERGY_FRACTION = 1e-3
ENERGY_FLOOR_W = 1e-4
# A tension may be this far below zero (rounding).
PUSH_TOLERANCE_N = 1e-9


@dataclasses.dataclass(frozen=True)
class Check:
    """One check: its name, whether it passed, the number measured, its
    limit, and one line saying what was measured where."""

    name: str
    passed: bool
    value: float | None
    limit: float | None
    detail: str

    def line(self) -> str:
        mark = "ok  " if self.passed else "FAIL"
        return f"{mark} {self.name}: {self.detail}"


@dataclasses.dataclass(frozen=True)
class PhysicsReport:
    """The checks of one run directory."""

    run_dir: str
    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    def lines(self) -> list[str]:
        return [c.line() for c in self.checks]

    def to_dict(self) -> dict:
        return {
            "run_dir": self.run_dir,
            "passed": self.passed,
            "checks": [dataclasses.asdict(c) for c in self.checks],
        }


def _states(signals: dict) -> np.ndarray:
    """The plant's states (N × 13) of the logs: `state`, or its parts."""
    if "state" in signals:
        return np.asarray(signals["state"], dtype=float)
    parts = ("quat_WP", "p_WP", "w_WP", "v_WP")
    if not all(p in signals for p in parts):
        raise ConfigError("check-physics: the run's signals hold no platform state")
    return np.column_stack([np.asarray(signals[p], dtype=float) for p in parts])


def _true_lengths(meta: dict, t: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The lengths the plant saw: +inf for a cable broken by a cable_break
    fault from its t_start on."""
    lengths = np.array(lengths, dtype=float)
    for fault in meta.get("scenario", {}).get("faults") or []:
        if fault.get("kind") == "cable_break":
            broken = t >= float(fault.get("t_start") or 0.0)
            lengths[broken, int(fault["cable"]) - 1] = math.inf
    return lengths


def check_pushing(signals: dict) -> Check:
    """No logged tension below −PUSH_TOLERANCE_N."""
    lowest = math.inf
    names = [n for n in ("tension_true", "tension_winch") if n in signals]
    for name in names:
        tau = np.asarray(signals[name], dtype=float)
        finite = tau[np.isfinite(tau)]
        if finite.size:
            lowest = min(lowest, float(finite.min()))
    passed = not lowest < -PUSH_TOLERANCE_N
    return Check(
        "no cable pushes",
        passed,
        lowest,
        -PUSH_TOLERANCE_N,
        f"lowest logged tension ({', '.join(names)}) {lowest:.3g} N",
    )


def check_balance(plant: CablePlant, t, x, lengths) -> Check:
    """Net force and torque of the recomputed cable forces and gravity at the
    samples where the platform is at rest."""
    robot = plant.robot
    v, w = x[:, 10:13], x[:, 7:10]
    if len(t) > 2:
        accel, alpha = np.gradient(v, t, axis=0), np.gradient(w, t, axis=0)
    else:
        accel, alpha = np.zeros_like(v), np.zeros_like(w)
    still = (
        (np.linalg.norm(v, axis=1) < REST_SPEED_M_PER_S)
        & (np.linalg.norm(w, axis=1) < REST_RATE_RAD_PER_S)
        & (np.linalg.norm(accel, axis=1) < REST_ACCEL_M_PER_S2)
        & (np.linalg.norm(alpha, axis=1) < REST_ANGULAR_ACCEL_RAD_PER_S2)
        & np.all(np.isfinite(x), axis=1)
    )
    # Still at every sample of the window around it.
    rest = still.copy()
    for shift in range(1, REST_WINDOW + 1):
        rest[shift:] &= still[:-shift]
        rest[:-shift] &= still[shift:]
    rest[:REST_WINDOW] = False
    rest[len(rest) - REST_WINDOW :] = False
    weight = robot.mass * float(np.linalg.norm(plant.gravity_W))
    size = float(np.max(np.linalg.norm(robot.p_PB - robot.p_PScm, axis=1)))
    if not rest.any():
        return Check(
            "static balance at rest",
            True,
            None,
            BALANCE_FRACTION,
            "not checked: the platform is never at rest in the logs",
        )
    worst, where = 0.0, None
    for k in np.flatnonzero(rest):
        static = np.concatenate([x[k][:7], np.zeros(6)])
        forces = plant.cable_forces(static, lengths[k])
        X = pose_from_state(x[k])
        p_Wcm = X.translation() + X.rotation().matrix() @ robot.p_PScm
        f = np.sum([c[1] for c in forces], axis=0) + robot.mass * plant.gravity_W
        torque = np.sum([np.cross(np.subtract(c[0], p_Wcm), c[1]) for c in forces], 0)
        residual = max(np.linalg.norm(f), np.linalg.norm(torque) / size) / weight
        if residual >= worst:
            worst, where = residual, t[k]
    return Check(
        "static balance at rest",
        worst <= BALANCE_FRACTION,
        worst,
        BALANCE_FRACTION,
        f"{int(rest.sum())} samples at rest; largest net wrench {worst:.2e} m g "
        f"(at t = {where:.2f} s), limit {BALANCE_FRACTION:g}",
    )


def check_energy(plant: CablePlant, t, x, lengths) -> Check:
    """At each logged state, the rate of change of the energy along the
    plant's own motion at the logged (fixed) lengths, by a central
    difference of CablePlant.energy over ±ENERGY_STEP_S: ≤ 0 for a plant
    whose forces derive from its potential and whose damping only takes."""
    usable = np.flatnonzero(np.all(np.isfinite(x), axis=1))
    if not usable.size:
        return Check("no energy created", True, None, None, "not checked: no states")
    rates, limits = np.empty(usable.size), np.empty(usable.size)
    for j, k in enumerate(usable):
        xdot = plant.derivatives(x[k], lengths[k])
        h = ENERGY_STEP_S
        plus = plant.energy(x[k] + h * xdot, lengths[k])
        minus = plant.energy(x[k] - h * xdot, lengths[k])
        rates[j] = (sum(plus.values()) - sum(minus.values())) / (2 * h)
        # The power the platform's kinetic energy exchanges, the scale.
        kinetic = abs(plus["kinetic"] - minus["kinetic"]) / (2 * h)
        limits[j] = ENERGY_FRACTION * kinetic + ENERGY_FLOOR_W
    excess = rates - limits
    j = int(np.argmax(excess)) if np.any(excess > 0) else int(np.argmax(rates))
    return Check(
        "no energy created",
        bool(np.all(excess <= 0.0)),
        float(rates[j]),
        float(limits[j]),
        f"{usable.size} states; the energy's rate at fixed lengths is at most "
        f"{rates[j]:.3g} W (t = {t[usable[j]]:.2f} s, limit there {limits[j]:.3g} "
        f"W: {ENERGY_FRACTION:g} of the kinetic power + {ENERGY_FLOOR_W:g} W); "
        f"damping takes up to {-rates.min():.3g} W",
    )


def check_physics(run_dir) -> PhysicsReport:
    """The three checks (the module's docstring) of a run directory."""
    path = Path(run_dir)
    if not (path / "meta.json").is_file():
        raise ConfigError(
            f"check-physics: {path} is not a run directory (no meta.json)"
        )
    try:
        meta, signals = read_run(path)
    except (OSError, ValueError, json.JSONDecodeError) as e:
        raise ConfigError(
            f"check-physics: cannot read the run in {path} ({e})"
        ) from None
    if "robot" not in meta or "cable_length" not in signals:
        raise ConfigError(
            f"check-physics: {path}: expected meta.json's robot and the logged "
            "cable_length"
        )
    robot = robot_from_meta(meta["robot"])
    gravity = np.asarray(meta.get("gravity", [0.0, 0.0, -9.81]), dtype=float)
    plant = CablePlant(robot, gravity_W=gravity, as_built=None)
    t = np.asarray(signals["t"], dtype=float)
    x = _states(signals)
    lengths = _true_lengths(meta, t, signals["cable_length"])
    checks = (
        check_pushing(signals),
        check_balance(plant, t, x, lengths),
        check_energy(plant, t, x, lengths),
    )
    return PhysicsReport(str(path), checks)
