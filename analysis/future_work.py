"""The paper's future work, answered in simulation: three studies, each a set
of closed-loop runs, findings with verdicts computed from the runs, and a
report, in the form of analysis/reproduce.py.

The paper closes with "validation of the proposed controller on a
fully-constrained CDPR and on a large-scale CDPR with elastic cables". With a
truth plant that has swivel pulleys, heavy sagging cables and calibration
errors while the controller keeps the paper's simple model, the simulator
can give that answer:

1. `acrobot`: ACROBOT made real (pulley radius, cable mass, drum
   calibration, the camera's intrinsics and lens) on E1–E6; each effect
   alone on E1, E2, E4, then all; reproduce's verdicts on both truths.
2. `cube`: the fully-constrained cube with a pretension low enough that
   4 cm and 8 cm of slack do slacken cables (tda pretension at 60 N, where
   the max-min pretension stretches the cables by 2–4 cm); VS alone,
   VS + TCA and VS + the TDA-based correction.
3. `cogiro`: CoGiRo, 15 × 11 × 6 m, as CASPR's model library gives it
   (robots/cogiro_caspr.yaml, read by import-caspr; its E4 scenario by the
   rule for any robot, τ_t CASPR's force_min, inside the static feasible
   workspace along the path) with heavy sagging cables; VS alone and
   VS + TCA at 4 and 8 cm of slack, the same without sag, and a 30 s run.

`future_work(out)` writes:

    acrobot/ cube/ cogiro/   run directories (meta.json, signals.npz,
                             metrics.json)
    figures/                 one PNG per study
    summary.json             {run: metrics} of every run
    findings.json            every finding: question, threshold, result,
                             verdict, the runs it reads
    report.md                the three tables, discussion, what the model
                             leaves out

Every finding's question and threshold was written before the runs were
looked at (FINDINGS); where one changed after a result, its `changed` says
so and the report prints it.
"""

import concurrent.futures
import json
import math
import multiprocessing
import os
import time
from pathlib import Path

import numpy as np

from analysis.metrics import stability_offline
from analysis.reproduce import Evidence, evaluate, fmt_value, in_band
from analysis.runs import quiet_worker
from cdpr_drake.common.files import write_json
from cdpr_drake.simulation.metrics import metrics_from_signals, robot_from_meta
from cdpr_drake.simulation.run_dir import has_signals, read_run
from cdpr_drake.systems.plant import CablePlant

STUDIES = ("acrobot", "cube", "cogiro")

# --- the robot as built: values and their sources ------------------------------------

# ACROBOT's exit pulleys: 2 cm radius swivel pulleys on the frame's top
# corners, the cable coming up the pillar (+z) into each: measured-like
# values, an assumption (the paper gives no pulley data).
ACROBOT_PULLEYS = ("robot.pulley_radius_m=[0.02]", "robot.pulley_axis_W=[[0, 0, 1]]")
# Dyneema SK78 2 mm braid: about 2.5 g/m (rope makers' data for a 2 mm
# 12-strand HMPE braid).
ACROBOT_CABLE_MASS = ("robot.cable_mass_per_length_kg_per_m=[0.0025]",)
# Drum radius known to ±0.5 % and the homing zero to 2 mm (one sigma):
# assumptions of a hand-calibrated laboratory winch.
ACROBOT_DRUMS = (
    "model_errors.drum_scale_error=!Uniform {min: -0.005, max: 0.005}",
    "model_errors.length_offset_error_m=!Gaussian {mean: 0, stddev: 0.002}",
)
# A calibrated industrial camera's residuals: focal lengths 1 %, principal
# point 3 px, k1 = -0.05 left uncorrected (assumptions).
ACROBOT_CAMERA = (
    "model_errors.focal_length_error=!Gaussian {mean: 0, stddev: 0.01}",
    "model_errors.principal_point_error_px=!Gaussian {mean: 0, stddev: 3}",
    "model_errors.distortion_k1=-0.05",
)
EFFECTS = {
    "pulleys": ACROBOT_PULLEYS,
    "cable_mass": ACROBOT_CABLE_MASS,
    "drums": ACROBOT_DRUMS,
    "camera": ACROBOT_CAMERA,
}
ALL_EFFECTS = tuple(o for e in EFFECTS.values() for o in e)
PAPER_EXPERIMENTS = ("E1", "E2", "E3", "E4", "E5", "E6")
POSE_ERROR_EXPERIMENTS = ("E1", "E2", "E4")
# Other draws of the model errors for the real truth of E1, E2, E4.
OTHER_SEEDS = (1, 2, 3, 4)

# The cube: the tda pretension (tensions closest to 60 N, all >= 10 N)
# instead of the scenario's max-min one, which drives one cable to 200 N and
# stretches them all by 2-4 cm, so that 4 cm of slack slackens nothing.
CUBE_PRETENSION = ("pretension=tda", "tda.tau_ref_N=60", "tda.tau_lb_N=10")
# CoGiRo's cables: Dyneema SK78 12-strand braid, 8 mm (robots/cogiro.yaml):
# about 0.040 kg/m (rope makers' data: 2.7 lb per 100 ft for a 5/16 in HMPE
# braid).
COGIRO_SAG = ("robot.cable_mass_per_length_kg_per_m=[0.04]",)
# CoGiRo's own geometry, mass and inertia (CASPR's model). The study's
# findings were written for the CoGiRo-class stand-in (robots/cogiro.yaml:
# ACROBOT's layout scaled to CoGiRo's frame) and kept, thresholds and all,
# when the study moved to this robot.
COGIRO_E4 = "cogiro_caspr_E4"
# The paper's Sec. IV-D on CoGiRo: a mobile robot's tag round a track.
COGIRO_TRACKING = "tracking_cogiro"
TRACKING_SCENARIOS = (COGIRO_TRACKING,)
# What changed in a study after its findings were written, for its report.
ROBOT_CHANGED = {
    "cogiro": "The robot changed after these findings were written: they were "
    "fixed, thresholds and all, for the CoGiRo-class stand-in (robots/"
    "cogiro.yaml, ACROBOT's layout scaled to CoGiRo's frame) and are kept "
    "unchanged for CoGiRo as CASPR's model gives it."
}


def _mode(mode: str) -> tuple:
    if mode == "none":
        return ("tca.enabled=false",)
    if mode == "tda":
        return ("tension_management=tda",)
    return ("tca.enabled=true",)


def run_plan(quick: bool = False) -> dict:
    """{study: {run: (scenario, overrides)}}: every run of the study."""
    acrobot = {}
    for e in PAPER_EXPERIMENTS:
        acrobot[f"{e}_nominal"] = (e, ())
        acrobot[f"{e}_real"] = (e, ALL_EFFECTS)
    for e in POSE_ERROR_EXPERIMENTS:
        for effect, overrides in EFFECTS.items():
            acrobot[f"{e}_{effect}"] = (e, overrides)
        for seed in OTHER_SEEDS:
            acrobot[f"{e}_real_seed{seed}"] = (e, ALL_EFFECTS + (f"seed={seed}",))
    cube = {}
    for slack_cm in (4, 8):
        for mode in ("none", "tca", "tda"):
            cube[f"slack{slack_cm}_{mode}"] = (
                "cube_E4",
                CUBE_PRETENSION + (f"slack_m={slack_cm / 100}",) + _mode(mode),
            )
    cogiro = {}
    for slack_cm in (4, 8):
        for mode in ("none", "tca"):
            cogiro[f"sag_slack{slack_cm}_{mode}"] = (
                COGIRO_E4,
                COGIRO_SAG + (f"slack_m={slack_cm / 100}",) + _mode(mode),
            )
    cogiro["straight_slack4_tca"] = (COGIRO_E4, ("slack_m=0.04",) + _mode("tca"))
    for mode in ("tca", "none"):
        cogiro[f"tracking_{mode}"] = (COGIRO_TRACKING, COGIRO_SAG + _mode(mode))
    cogiro["sag_long_tca"] = (
        COGIRO_E4,
        COGIRO_SAG + ("slack_m=0.04", "duration_s=30") + _mode("tca"),
    )
    # The TDA's gain doubled, still under the monotone bound l / (EA T) of
    # every cube cable: a sensitivity run, not a tuning (its finding says so).
    cube["slack4_tda_k2x"] = (
        "cube_E4",
        CUBE_PRETENSION + ("slack_m=0.04", "tda.k=0.003") + _mode("tda"),
    )
    plan = {"acrobot": acrobot, "cube": cube, "cogiro": cogiro}
    if quick:
        keep = {
            "acrobot": ("E1_real",),
            "cube": ("slack4_tca",),
            "cogiro": ("sag_slack4_tca",),
        }
        plan = {s: {r: plan[s][r] for r in keep[s]} for s in STUDIES}
    return plan


# --- running ------------------------------------------------------------------------


def run_one(scenario: str, overrides, out) -> dict:
    """Simulates one run into `out` (a tracking run for a tracking scenario);
    returns its meta.json (or the failure)."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.model.tracking import load_tracking_scenario
    from cdpr_drake.simulation.closed_loop import run
    from cdpr_drake.simulation.tracking import run_tracking

    try:
        if scenario in TRACKING_SCENARIOS:
            run_tracking(load_tracking_scenario(scenario, list(overrides)), out)
            return json.loads((Path(out) / "meta.json").read_text())
        return run(load_scenario(scenario, list(overrides)), out, meshcat=None).meta
    except Exception as e:  # the run directory says so too
        return {"status": "failed", "failure": str(e)}


def run_study_runs(out, plan: dict, common=(), jobs=None) -> dict:
    """Runs every run of `plan` into out/study/run, `jobs` at a time."""
    from cdpr_drake.model.scenario import load_scenario
    from cdpr_drake.model.tracking import load_tracking_scenario

    tasks = [
        (study, name, scenario, tuple(common) + tuple(overrides))
        for study, runs in plan.items()
        for name, (scenario, overrides) in runs.items()
    ]
    for _, _, scenario, overrides in tasks:  # bad input fails here, once
        if scenario in TRACKING_SCENARIOS:
            load_tracking_scenario(scenario, list(overrides))
        else:
            load_scenario(scenario, list(overrides))
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(tasks)))
    metas = {}
    if jobs == 1:
        for study, name, scenario, overrides in tasks:
            metas[f"{study}/{name}"] = run_one(scenario, overrides, out / study / name)
        return metas
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(
        jobs, mp_context=context, initializer=quiet_worker
    ) as pool:
        futures = {
            pool.submit(run_one, scenario, overrides, out / study / name): (
                f"{study}/{name}"
            )
            for study, name, scenario, overrides in tasks
        }
        for future in concurrent.futures.as_completed(futures):
            metas[futures[future]] = future.result()
    return metas


def physics_check(run_dir) -> dict:
    """The real-robot physics check of a run directory (check-physics:
    static balance at rest, no cable pushing, no energy created), as
    {"ok": bool, "by": ..., "checks": ...}; where that check is not there,
    this module's own smaller one (no cable pushes: the true tensions are
    never below zero). A check that cannot run is "ok": False with its
    error: a verdict is never YES on a check that did not run."""
    try:
        from cdpr_drake.simulation.check_physics import check_physics
    except ImportError:
        check_physics = None
    if check_physics is not None:
        try:
            report = check_physics(run_dir)
        except Exception as e:  # the study goes on; the finding says so
            return {"ok": False, "by": "check-physics", "error": repr(e)}
        return {"ok": report.passed, "by": "check-physics", **report.to_dict()}
    _, s = read_run(run_dir)
    lowest = min(
        float(np.nanmin(s[k])) for k in ("tension_true", "tension_winch") if k in s
    )
    return {
        "ok": lowest >= 0.0,
        "by": "no cable pushing (the study's own check)",
        "checks": {"lowest_true_tension_N": lowest},
    }


# --- what the findings read ---------------------------------------------------------


# The platform's state in the logs, in CablePlant's order.
STATE_SIGNALS = ("quat_WP", "p_WP", "w_WP", "v_WP")


def platform_states(s: dict) -> np.ndarray:
    """The logged platform states (N × 13, CablePlant's order)."""
    if "state" in s:
        return np.asarray(s["state"], dtype=float)
    return np.column_stack([np.asarray(s[n], dtype=float) for n in STATE_SIGNALS])


def tracking_metrics(run_dir: Path, meta: dict) -> dict:
    """A tracking run's metrics.json and its laps, with its status."""
    metrics = json.loads((run_dir / "metrics.json").read_text())
    metrics["laps"] = json.loads((run_dir / "laps.json").read_text())["laps"]
    metrics["status"] = meta.get("status")
    metrics["failure"] = meta.get("failure") or metrics.get("failure_reason")
    return metrics


def zero_text(z: dict) -> str:
    """Runs.zero_tensions in words."""
    if not z["count"]:
        return "no sample at exactly 0 N"
    lo, hi = z["pull_N"]
    return (
        f"{z['count']} sample(s) at exactly 0 N, {z['dynamic']} of them a "
        f"dynamic slack (without damping the cable pulls {lo:.1f}–{hi:.1f} N "
        f"there; the platform moves at up to {z['speed']:.2f} m/s)"
    )


class Runs:
    """The runs of the study: meta, signals, metrics and physics check of
    each, by "study/run"."""

    def __init__(self, out):
        self.out = Path(out)
        self.meta, self.signals, self.metrics, self.physics = {}, {}, {}, {}
        for study in STUDIES:
            folder = self.out / study
            if not folder.is_dir():
                continue
            for run_dir in sorted(folder.iterdir()):
                if not has_signals(run_dir):
                    continue
                key = f"{study}/{run_dir.name}"
                meta, s = read_run(run_dir)
                if (run_dir / "laps.json").is_file():  # a tracking run
                    self.meta[key], self.signals[key] = meta, s
                    self.metrics[key] = tracking_metrics(run_dir, meta)
                    self.physics[key] = physics_check(run_dir)
                    continue
                stability = stability_offline(meta, s)
                metrics = metrics_from_signals(meta, s, stability)
                metrics["status"] = meta.get("status")
                metrics["failure"] = meta.get("failure")
                metrics["true_pose_error_m"] = true_goal_error(meta, s)
                write_json(run_dir / "metrics.json", metrics)
                self.meta[key], self.signals[key] = meta, s
                self.metrics[key] = metrics
                self.physics[key] = physics_check(run_dir)

    def has(self, *keys) -> bool:
        return all(k in self.metrics for k in keys)

    def m(self, key: str, field: str):
        return self.metrics[key][field]

    def tau_t(self, key: str) -> float:
        return float(self.meta[key]["scenario"]["tca"]["tau_threshold_N"])

    def tension(self, key: str) -> np.ndarray:
        return np.asarray(self.signals[key]["tension_measured"], dtype=float)

    def identical(self, a: str, b: str) -> bool:
        """Whether two runs logged the same features and pose, bit for bit."""
        return all(
            np.array_equal(self.signals[a][k], self.signals[b][k])
            for k in ("features", "p_WP", "p_WP_hat")
        )

    def true_tension(self, key: str) -> np.ndarray:
        return np.asarray(self.signals[key]["tension_true"], dtype=float)

    def zero_tensions(self, key: str, cables=None) -> dict:
        """The samples where a cable's true tension is exactly 0 N, and of
        them those of a dynamic slack: the same cable without damping
        (its quasi-static pull at the logged state and lengths) pulls
        there, so the chord shortened faster than the cable relaxes and
        the damper took the pull away. With the undamped pulls' range and
        the platform's top speed at those samples."""
        s = self.signals[key]
        tension = self.true_tension(key)
        if cables is not None:
            tension = tension[:, [c - 1 for c in cables]]
        rows, columns = np.nonzero(tension <= 0.0)
        if cables is not None:
            columns = np.asarray([cables[c] - 1 for c in columns], dtype=int)
        found = {"count": len(rows), "dynamic": 0, "pull_N": None, "speed": None}
        if not len(rows):
            return found
        robot = robot_from_meta(self.meta[key]["robot"])
        plant = CablePlant(robot.with_changes(cable_damping_Ns_per_m=[0.0]))
        x = platform_states(s)
        pulls = np.asarray(
            [
                plant.cable_forces(x[k], s["cable_length"][k])[i][3]
                for k, i in zip(rows, columns, strict=True)
            ]
        )
        speed = np.linalg.norm(x[rows, 10:13], axis=1)
        found.update(
            dynamic=int(np.sum(pulls > 0.0)),
            pull_N=(float(pulls.min()), float(pulls.max())),
            speed=float(speed.max()),
        )
        return found

    def recovery(self, key: str, cables=(1, 2)):
        """When the last of `cables` is above τ_t for good (None: never, or
        one was never slack)."""
        r = self.m(key, "slack_recovery_time_s")
        times = [r.get(f"C{c}") for c in cables]
        return None if None in times else max(times)

    def ended_ok(self, key: str) -> bool:
        return self.m(key, "status") == "ok"

    def taut_at_end(self, key: str) -> int:
        return int(np.sum(self.tension(key)[-1] >= self.tau_t(key)))

    def reproduce_verdicts(self, suffix: str) -> dict:
        """reproduce's FINDINGS on the acrobot runs E1..E6 named E*_suffix."""
        names = {e: f"acrobot/{e}_{suffix}" for e in PAPER_EXPERIMENTS}
        present = {e: k for e, k in names.items() if k in self.metrics}
        runs = {e: (self.meta[k], self.signals[k]) for e, k in present.items()}
        summary = {e: self.metrics[k] for e, k in present.items()}
        stability = {e: stability_offline(*runs[e]) for e in runs}
        rows = evaluate(Evidence(runs, summary, stability))
        return {r["paper"]: r["verdict"] for r in rows}


def true_goal_error(meta: dict, s: dict) -> float:
    """|p_WP(end) − desired_pose| (m): where the platform really ends."""
    goal = np.asarray(meta["scenario"]["desired_pose"]["xyz"], dtype=float)
    return float(np.linalg.norm(np.asarray(s["p_WP"][-1], dtype=float) - goal))


def _finding(study, question, threshold, needs, result, verdict, changed=""):
    return dict(
        study=study,
        question=question,
        threshold=threshold,
        needs=needs,
        result=result,
        verdict=verdict,
        changed=changed,
    )


# --- the findings, fixed before the runs were looked at ------------------------------

PAPER_POSE_BAND_M = (0.015, 0.06)  # "about 3 cm": x/2 to 2x, as reproduce
PAPER_POSE_BAND_DEG = (1.0, 4.0)  # "about 2°"


def _pose_error_cell(r: Runs, key: str) -> str:
    return f"{100 * r.m(key, 'final_pose_error_m'):.1f} cm / " + fmt_value(
        r.m(key, "final_pose_error_deg"), "°", 1
    )


def _in_band(r: Runs, key: str) -> bool:
    return in_band(r.m(key, "final_pose_error_m"), PAPER_POSE_BAND_M) and in_band(
        r.m(key, "final_pose_error_deg"), PAPER_POSE_BAND_DEG
    )


def _in_band_count(r: Runs, keys) -> int:
    return sum(_in_band(r, k) for k in keys)


def _seed_spread(r: Runs, keys) -> str:
    cm = [100 * r.m(k, "final_pose_error_m") for k in keys]
    deg = [r.m(k, "final_pose_error_deg") for k in keys]
    return (
        f"{min(cm):.1f}–{max(cm):.1f} cm, {min(deg):.1f}–{max(deg):.1f}°; "
        f"in the band in {_in_band_count(r, keys)} of {len(keys)}"
    )


def _effect_table(r: Runs, e: str) -> str:
    cells = [f"nominal {_pose_error_cell(r, f'acrobot/{e}_nominal')}"]
    for effect in (*EFFECTS, "real"):
        key = f"acrobot/{e}_{effect}"
        if key in r.metrics:
            same = effect != "real" and r.identical(key, f"acrobot/{e}_nominal")
            cells.append(
                f"{effect} {_pose_error_cell(r, key)}"
                + (" (signals identical to nominal: no effect)" if same else "")
            )
    return "; ".join(cells)


def _additivity(r: Runs, e: str):
    """(sum of the single effects' increments, the all-at-once increment)
    of the final position error, m."""
    base = r.m(f"acrobot/{e}_nominal", "final_pose_error_m")
    single = sum(r.m(f"acrobot/{e}_{x}", "final_pose_error_m") - base for x in EFFECTS)
    return single, r.m(f"acrobot/{e}_real", "final_pose_error_m") - base


def _changed_verdicts(r: Runs) -> list[str]:
    nominal, real = r.reproduce_verdicts("nominal"), r.reproduce_verdicts("real")
    return [
        f"{k}: {nominal[k]} → {real[k]}"
        for k in nominal
        if k in real and nominal[k] != real[k]
    ]


def _acrobot_findings() -> list:
    rows = []
    for e in POSE_ERROR_EXPERIMENTS:
        key = f"acrobot/{e}_real"
        rows.append(
            _finding(
                "acrobot",
                f"Does {e}'s pose error reach the paper's about 3 cm / 2° with the "
                "real-robot truth, untuned?",
                "1.5–6 cm and 1–4° (about x: x/2 to 2x, as reproduce)",
                (key,),
                lambda r, key=key: _pose_error_cell(r, key),
                lambda r, key=key: (
                    in_band(r.m(key, "final_pose_error_m"), PAPER_POSE_BAND_M)
                    and in_band(r.m(key, "final_pose_error_deg"), PAPER_POSE_BAND_DEG)
                ),
            )
        )
    for e in POSE_ERROR_EXPERIMENTS:
        needs = tuple(f"acrobot/{e}_{x}" for x in (*EFFECTS, "nominal", "real"))
        rows.append(
            _finding(
                "acrobot",
                f"{e}: which effect contributes how much, and do the single "
                "effects add up to all of them at once?",
                "sum of the single-effect increments of the position error within "
                "a factor 2 of the all-at-once increment (same sign)",
                needs,
                lambda r, e=e: (
                    _effect_table(r, e)
                    + "; increments sum {:.1f} mm, all {:.1f} mm".format(
                        *(1e3 * v for v in _additivity(r, e))
                    )
                ),
                lambda r, e=e: (
                    _additivity(r, e)[0] * _additivity(r, e)[1] > 0
                    and 0.5 <= _additivity(r, e)[0] / _additivity(r, e)[1] <= 2.0
                ),
            )
        )
    for e in POSE_ERROR_EXPERIMENTS:
        keys = (f"acrobot/{e}_real",) + tuple(
            f"acrobot/{e}_real_seed{k}" for k in OTHER_SEEDS
        )
        rows.append(
            _finding(
                "acrobot",
                f"Over {len(keys)} draws of the model errors (seeds 0–"
                f"{OTHER_SEEDS[-1]}), does {e}'s pose error with the real-robot "
                "truth reach the paper's about 3 cm / 2°?",
                "1.5–6 cm and 1–4° in at least 3 of the 5 draws",
                keys,
                lambda r, keys=keys: _seed_spread(r, keys),
                lambda r, keys=keys: _in_band_count(r, keys) >= 3,
                changed="added after the one-seed runs above, to see whether "
                "another draw of the model errors closes the gap",
            )
        )
    rows.append(
        _finding(
            "acrobot",
            "Does the real-robot truth change any of reproduce's verdicts?",
            "any verdict of reproduce's findings differs between the nominal and "
            "the real truth on E1–E6",
            tuple(
                f"acrobot/{e}_{s}"
                for e in PAPER_EXPERIMENTS
                for s in ("nominal", "real")
            ),
            lambda r: "; ".join(_changed_verdicts(r)) or "none change",
            lambda r: bool(_changed_verdicts(r)),
        )
    )
    return rows


CUBE_ANTAGONISTS = (5, 6, 7, 8)  # the bottom cables, pulling against C1-C4


def _slack_at_start(r: Runs, key: str) -> list[int]:
    tau = r.tension(key)
    return [i + 1 for i in np.nonzero(tau[0] < r.tau_t(key))[0]]


def _peak(r: Runs, key: str, cables) -> float:
    tau = r.tension(key)
    return float(np.max(tau[:, [c - 1 for c in cables]]))


def _antagonism(r: Runs, key: str) -> str:
    """Which cables start below τ_t and their recovery, and the peak against
    the start of the others' tensions before the run's last second."""
    tau, t = r.tension(key), np.asarray(r.signals[key]["t"], dtype=float)
    low = r.m(key, "slack_recovery_time_s")
    others = [i for i in range(tau.shape[1]) if f"C{i + 1}" not in low]
    before = t <= t[-1] - 1.0
    cells = [
        "below τ_t at t = 0: "
        + ", ".join(f"{c} (recovered {fmt_value(v, ' s')})" for c, v in low.items())
    ]
    if others and before.any():
        rise = {i + 1: (tau[0, i], float(np.max(tau[before, i]))) for i in others}
        top = sorted(rise.items(), key=lambda x: x[1][0] - x[1][1])[:3]
        cells.append(
            "largest rises of the others: "
            + ", ".join(f"C{c} {a:.0f} → {b:.0f} N" for c, (a, b) in top)
        )
    return "; ".join(cells)


def _cube_findings() -> list:
    rows = []
    for slack in (4, 8):
        k = f"cube/slack{slack}_none"
        rows.append(
            _finding(
                "cube",
                f"With {slack} cm of slack on C1/C2, are C1 and C2 slack at the "
                "start (measured tension below τ_t)?",
                "both C1 and C2 below τ_t = 10 N at t = 0",
                (k,),
                lambda r, k=k: (
                    "slack at t = 0: "
                    + (", ".join(f"C{c}" for c in _slack_at_start(r, k)) or "none")
                ),
                lambda r, k=k: {1, 2} <= set(_slack_at_start(r, k)),
            )
        )
        for mode in ("none", "tca", "tda"):
            k = f"cube/slack{slack}_{mode}"
            label = {"none": "VS alone", "tca": "VS + TCA", "tda": "VS + TDA"}[mode]
            rows.append(
                _finding(
                    "cube",
                    f"{slack} cm, {label}: does the run end at the goal with every "
                    "cable taut?",
                    "status ok, converged to s*, all 8 cables ≥ τ_t at the end",
                    (k,),
                    lambda r, k=k: (
                        f"{r.m(k, 'status')}"
                        + (f" ({r.m(k, 'failure')})" if r.m(k, "failure") else "")
                        + f", converged {fmt_value(r.m(k, 'converged'))}, "
                        f"{r.taut_at_end(k)} taut at the end, platform "
                        f"{100 * r.m(k, 'true_pose_error_m'):.1f} cm from the goal"
                    ),
                    lambda r, k=k: (
                        r.ended_ok(k) and r.m(k, "converged") and r.taut_at_end(k) == 8
                    ),
                )
            )
        k = f"cube/slack{slack}_tca"
        rows.append(
            _finding(
                "cube",
                f"{slack} cm, VS + TCA: are the cables below τ_t at t = 0 "
                "recovered, and how do the other cables' tensions move meanwhile?",
                "every cable below τ_t at t = 0 above it for good by the end",
                (k,),
                lambda r, k=k: _antagonism(r, k),
                lambda r, k=k: all(
                    v is not None for v in r.m(k, "slack_recovery_time_s").values()
                ),
                changed="added after the runs showed that the slack moves at once "
                "to other cables than C1/C2",
            )
        )
        if slack == 4:
            k = "cube/slack4_tda_k2x"
            rows.append(
                _finding(
                    "cube",
                    "4 cm, VS + TDA with k doubled (0.003 m/(N s), under the "
                    "bound l/(EA T) of every cable): does the run end at the goal "
                    "with every cable taut?",
                    "status ok, converged to s*, all 8 cables ≥ τ_t at the end",
                    (k,),
                    lambda r, k=k: (
                        f"{r.m(k, 'status')}"
                        + (f" ({r.m(k, 'failure')})" if r.m(k, "failure") else "")
                        + f", {r.taut_at_end(k)} taut at the end"
                    ),
                    lambda r, k=k: (
                        r.ended_ok(k) and r.m(k, "converged") and r.taut_at_end(k) == 8
                    ),
                    changed="added after the TDA run failed, to see whether its "
                    "gain is the reason",
                )
            )
        k_tca, k_none = f"cube/slack{slack}_tca", f"cube/slack{slack}_none"
        rows.append(
            _finding(
                "cube",
                f"{slack} cm: antagonism — does TCA shortening the slack cables "
                "drive the bottom cables C5–C8 above the rating?",
                "peak measured tension of C5–C8 under TCA above max_tension 200 N "
                "(YES is bad)",
                (k_tca, k_none),
                lambda r, a=k_tca, b=k_none: (
                    f"peak C5–C8: {_peak(r, a, CUBE_ANTAGONISTS):.1f} N with TCA, "
                    f"{_peak(r, b, CUBE_ANTAGONISTS):.1f} N without"
                ),
                lambda r, a=k_tca: _peak(r, a, CUBE_ANTAGONISTS) > 200.0,
            )
        )
    return rows


def _size(r: Runs, key: str) -> float:
    """The diagonal of the robot's exit-point box, m."""
    p_WA = np.asarray(r.meta[key]["robot"]["exit_points_W"], dtype=float)
    return float(np.linalg.norm(p_WA.max(axis=0) - p_WA.min(axis=0)))


def _tda_story(r: Runs, key: str) -> str:
    """The numbers of the TDA correction's loss of a cable: the first cable
    that falls below τ_t after 0.5 s while the TDA asks for more, its VS
    and correction rates there, and the platform's angular speed after."""
    s = r.signals[key]
    t = np.asarray(s["t"], dtype=float)
    tau, tau_d = r.tension(key), np.asarray(s["tension_desired"], dtype=float)
    k_tda = float(r.meta[key]["scenario"]["tda"]["k"])
    low = (tau < r.tau_t(key)) & (tau_d >= r.tau_t(key)) & (t[:, None] > 0.5)
    hits = np.argwhere(low)
    if not len(hits):
        return "No cable the TDA asks tension of falls below τ_t after 0.5 s."
    n, c = hits[0]
    vs = 1e3 * float(s["cable_velocity_vs"][n, c])
    corr = 1e3 * float(s["cable_velocity_tca"][n, c])
    w = np.linalg.norm(np.asarray(s["w_WP"], dtype=float), axis=1)
    later = slice(n, min(len(t), n + 10))
    text = (
        f"At t = {t[n]:.2f} s C{c + 1} falls below τ_t while the TDA asks "
        f"{tau_d[n, c]:.0f} N of it: the VS pays it out at {vs:.0f} mm/s and "
        f"the correction, at most k τ_d = {1e3 * k_tda * tau_d[n, c]:.0f} mm/s "
        f"(k = {k_tda:g} m/(N s)), takes in {-corr:.0f} mm/s; the platform's "
        f"angular speed then goes from {w[n]:.1f} to {w[later].max():.1f} rad/s "
        "within 0.4 s (the crossed cube unwinds once its pretension is lost)"
    )
    k2 = "cube/slack4_tda_k2x"
    if k2 in r.metrics:
        text += (
            f". With k doubled ({r.meta[k2]['scenario']['tda']['k']:g}, still "
            "under the bound l/(EA T) of every cable) the run ends "
            f"{r.m(k2, 'status')}"
            + (f" ({r.m(k2, 'failure')})" if r.m(k2, "failure") else "")
            + ": the gain alone does not make the correction stable as wired"
        )
    return text + "."


def _cogiro_findings() -> list:
    rows = []
    for slack in (4, 8):
        k = f"cogiro/sag_slack{slack}_none"
        rows.append(
            _finding(
                "cogiro",
                f"{slack} cm slack on sagging cables: does the measured tension of "
                "C1/C2 stay above zero while they are slack (it never reaches 0)?",
                "min over the run of C1/C2's measured tension > 0 N",
                (k,),
                lambda r, k=k: (
                    f"min C1/C2 {np.min(r.tension(k)[:, :2]):.1f} N "
                    f"(τ_t = {r.tau_t(k):.0f} N)"
                ),
                lambda r, k=k: float(np.min(r.tension(k)[:, :2])) > 0.0,
            )
        )
        rows.append(
            _finding(
                "cogiro",
                f"{slack} cm slack on sagging cables: at the start, and over the "
                "run, does the true tension of C1/C2 at the platform stay above "
                "zero (a hanging cable pulls with its weight)?",
                "C1/C2's true tension at t = 0 > 0 N, and its minimum over the "
                "run > 0 N",
                (k,),
                lambda r, k=k: (
                    "at t = 0: "
                    + ", ".join(f"{v:.1f} N" for v in r.true_tension(k)[0, :2])
                    + f"; min {np.min(r.true_tension(k)[:, :2]):.2f} N; "
                    + zero_text(r.zero_tensions(k, cables=(1, 2)))
                    + f" of {len(r.true_tension(k))}"
                ),
                lambda r, k=k: float(np.min(r.true_tension(k)[:, :2])) > 0.0,
                changed="added after the run above: its measured tension went "
                "below zero through the sensors' 2.5 N accuracy, which does not "
                "answer the question about the cable itself",
            )
        )
        k = f"cogiro/sag_slack{slack}_tca"
        rows.append(
            _finding(
                "cogiro",
                f"{slack} cm, sagging cables: does the TCA still detect the slack "
                "(C1/C2 below τ_t at t = 0) and recover it?",
                "C1 and C2 below τ_t = 100 N at t = 0, both above it for good "
                "within 2 s",
                (k,),
                lambda r, k=k: (
                    "slack at t = 0: "
                    + (", ".join(f"C{c}" for c in _slack_at_start(r, k)) or "none")
                    + f"; recovered at {fmt_value(r.recovery(k), ' s')}"
                ),
                lambda r, k=k: (
                    {1, 2} <= set(_slack_at_start(r, k))
                    and in_band(r.recovery(k), (0.0, 2.0))
                ),
            )
        )
    a, c = "acrobot/E4_real", "cogiro/sag_slack4_tca"
    rows.append(
        _finding(
            "cogiro",
            "E4 on CoGiRo with sag against E4 on ACROBOT made real: pose error "
            "relative to the robot's size, recovery time, Π > 0",
            "CoGiRo's relative pose error at most ACROBOT's, recovery at most "
            "ACROBOT's + 1 s, Π > 0 fraction at least ACROBOT's − 0.05",
            (a, c),
            lambda r: (
                f"pose error / size: CoGiRo "
                f"{r.m(c, 'final_pose_error_m') / _size(r, c):.4f}, ACROBOT "
                f"{r.m(a, 'final_pose_error_m') / _size(r, a):.4f}; recovery "
                f"{fmt_value(r.recovery(c), ' s')} vs "
                f"{fmt_value(r.recovery(a), ' s')}; "
                f"Π > 0 {r.m(c, 'stable_fraction'):.3f} vs "
                f"{r.m(a, 'stable_fraction'):.3f}"
            ),
            lambda r: (
                r.m(c, "final_pose_error_m") / _size(r, c)
                <= r.m(a, "final_pose_error_m") / _size(r, a)
                and r.recovery(c) is not None
                and r.recovery(a) is not None
                and r.recovery(c) <= r.recovery(a) + 1.0
                and r.m(c, "stable_fraction") >= r.m(a, "stable_fraction") - 0.05
            ),
        )
    )
    s, n = "cogiro/sag_slack4_tca", "cogiro/straight_slack4_tca"
    rows.append(
        _finding(
            "cogiro",
            "Does sag change E4's outcome on CoGiRo (sag against straight cables)?",
            "recovery times within 0.2 s and final pose errors within 5 mm",
            (s, n),
            lambda r: (
                f"recovery {fmt_value(r.recovery(s), ' s')} vs "
                f"{fmt_value(r.recovery(n), ' s')}"
                f"; pose error {100 * r.m(s, 'final_pose_error_m'):.1f} vs "
                f"{100 * r.m(n, 'final_pose_error_m'):.1f} cm"
            ),
            lambda r: (
                r.recovery(s) is not None
                and r.recovery(n) is not None
                and abs(r.recovery(s) - r.recovery(n)) <= 0.2
                and abs(r.m(s, "final_pose_error_m") - r.m(n, "final_pose_error_m"))
                <= 0.005
            ),
        )
    )
    k = "cogiro/sag_long_tca"
    rows.append(
        _finding(
            "cogiro",
            "A 30 s run with sag and TCA: does it stay at the goal with all cables "
            "taut?",
            "status ok, converged, all 8 cables ≥ τ_t at the end",
            (k,),
            lambda r: (
                f"{r.m(k, 'status')}, converged {fmt_value(r.m(k, 'converged'))}, "
                f"{r.taut_at_end(k)} taut at the end"
            ),
            lambda r: r.ended_ok(k) and r.m(k, "converged") and r.taut_at_end(k) == 8,
        )
    )
    for mode, label in (("tca", "VS + TCA"), ("none", "VS alone")):
        k = f"cogiro/tracking_{mode}"
        rows.append(
            _finding(
                "cogiro",
                f"Tracking a mobile robot's tag with sagging cables, {label}: "
                "does it complete every lap (the paper's Sec. IV-D, where VS "
                "alone failed by slack in lap 29 on ACROBOT)?",
                "status ok and every requested lap completed",
                (k,),
                lambda r, k=k: _tracking_cell(r, k),
                lambda r, k=k: (
                    r.ended_ok(k)
                    and r.m(k, "laps_completed") == r.m(k, "laps_requested")
                ),
                changed="added with the tracking runs, after the study's other "
                "runs had been looked at",
            )
        )
    return rows


def _tracking_cell(r: Runs, key: str) -> str:
    laps = r.m(key, "laps")
    failure = r.m(key, "failure")
    lost = max(lap["stability_lost_fraction"] for lap in laps)
    below = max(lap["slack_time_fraction"] for lap in laps)
    return (
        f"{r.m(key, 'status')}"
        + (f" ({failure})" if failure else "")
        + f", {r.m(key, 'laps_completed')} of {r.m(key, 'laps_requested')} laps; "
        f"pose estimate {100 * r.m(key, 'pose_error_mean_m'):.1f} cm off on "
        f"average; up to {max(lap['max_slack_cables'] for lap in laps)} cable(s) "
        f"below τ_t at once and some cable below it {below:.0%} of a lap at most; "
        f"Π > 0 lost {lost:.0%} of a lap at most"
    )


def _physics_failures(r: Runs, failing: list) -> str:
    """The failing runs grouped by what failed: "; <what>: runs"."""
    groups = {}
    for key in failing:
        p = r.physics[key]
        if "error" in p:
            what = f"the check could not run ({p['error']})"
        else:
            names = [c["name"] for c in p.get("checks", []) if not c["passed"]]
            what = "fails " + (", ".join(names) or "(see physics.json)")
        groups.setdefault(what, []).append(key.split("/", 1)[1])
    return "".join(f"; {what}: {', '.join(keys)}" for what, keys in groups.items())


def _physics_finding(study: str):
    def keys(r):
        return [k for k in r.metrics if k.startswith(study + "/")]

    return _finding(
        study,
        "Does every run of the study pass the physics check?",
        "every run's check ok",
        (),
        lambda r: (
            f"{sum(r.physics[k]['ok'] for k in keys(r))} of {len(keys(r))} ok"
            + _physics_failures(r, [k for k in keys(r) if not r.physics[k]["ok"]])
            + f" (by {', '.join(sorted({r.physics[k]['by'] for k in keys(r)}))})"
        ),
        lambda r: bool(keys(r)) and all(r.physics[k]["ok"] for k in keys(r)),
    )


FINDINGS = [
    *_acrobot_findings(),
    _physics_finding("acrobot"),
    *_cube_findings(),
    _physics_finding("cube"),
    *_cogiro_findings(),
    _physics_finding("cogiro"),
]


def evaluate_findings(r: Runs) -> list[dict]:
    """Every finding with its result and verdict (YES / NO, n/a when a run
    it needs is missing), computed from the runs."""
    rows = []
    for f in FINDINGS:
        row = dict(
            study=f["study"],
            question=f["question"],
            threshold=f["threshold"],
            runs=list(f["needs"]),
            changed=f["changed"],
        )
        if not r.has(*f["needs"]):
            row.update(result="not run", verdict="n/a")
        else:
            try:
                row["result"] = f["result"](r)
                row["verdict"] = "YES" if f["verdict"](r) else "NO"
            except (TypeError, KeyError, ZeroDivisionError, ValueError) as e:
                row.update(result=f"cannot tell ({e})", verdict="NO")
        rows.append(row)
    return rows


# --- figures ------------------------------------------------------------------------


def write_figures(r: Runs, out_dir) -> list[Path]:
    """One PNG per study that has runs."""
    # No backend chosen here: the command line picks Agg, a notebook its own.
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    keys = [k for k in r.metrics if k.startswith("acrobot/")]
    if keys:
        fig, ax = plt.subplots(figsize=(7, 3.2))
        variants = ("nominal", *EFFECTS, "real")
        for j, e in enumerate(POSE_ERROR_EXPERIMENTS):
            for i, v in enumerate(variants):
                k = f"acrobot/{e}_{v}"
                if k in r.metrics:
                    ax.bar(
                        j * (len(variants) + 1) + i,
                        100 * r.m(k, "final_pose_error_m"),
                        color=f"C{i}",
                        label=v if j == 0 else None,
                    )
        ax.axhspan(1.5, 6.0, color="0.9", zorder=-1, label="paper: about 3 cm")
        ax.set_xticks(
            [j * (len(variants) + 1) + len(variants) / 2 - 0.5 for j in range(3)],
            POSE_ERROR_EXPERIMENTS,
        )
        ax.set_ylabel("final pose error [cm]")
        ax.set_title("ACROBOT made real: each effect alone, then all")
        ax.legend(fontsize=7, ncol=3)
        paths.append(_save(fig, out_dir / "future_work_acrobot.png"))
    for study, cables, title in (
        ("cube", (1, 2, 5, 6), "fully-constrained cube, 4 cm slack on C1/C2"),
        ("cogiro", (1, 2), "CoGiRo, sagging cables, slack on C1/C2"),
    ):
        keys = [k for k in r.metrics if k.startswith(study + "/")]
        if not keys:
            continue
        shown = [
            k for k in keys if not any(w in k for w in ("slack8", "long", "tracking"))
        ]
        fig, axes = plt.subplots(
            1, len(shown) + 1, figsize=(2.6 * (len(shown) + 1), 3.0), squeeze=False
        )
        axes = axes[0]
        for ax, k in zip(axes[:-1], shown, strict=True):
            t = np.asarray(r.signals[k]["t"])
            tau = r.tension(k)
            for c in range(tau.shape[1]):
                bold = c + 1 in cables
                ax.plot(
                    t,
                    tau[:, c],
                    lw=1.0 if bold else 0.5,
                    color=f"C{c}",
                    alpha=1.0 if bold else 0.5,
                    label=f"C{c + 1}",
                )
            ax.axhline(r.tau_t(k), color="k", ls=":", lw=0.8)
            ax.set_title(k.split("/")[1], fontsize=8)
            ax.set_xlabel("t [s]")
            axes[-1].plot(
                t, np.asarray(r.signals[k]["n_taut"]), lw=0.8, label=k.split("/")[1]
            )
        axes[0].set_ylabel("measured tension [N] (τ_t dotted)")
        axes[0].legend(fontsize=5, ncol=2)
        axes[-1].set_xlabel("t [s]")
        axes[-1].set_ylabel("taut cables")
        axes[-1].legend(fontsize=6)
        fig.suptitle(title, fontsize=9)
        paths.append(_save(fig, out_dir / f"future_work_{study}.png"))
    return paths


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


# --- report -------------------------------------------------------------------------

TITLES = {
    "acrobot": "1. ACROBOT made real (E1–E6)",
    "cube": "2. A fully-constrained CDPR (the cube)",
    "cogiro": "3. A large-scale CDPR with elastic, sagging cables (CoGiRo)",
}

LEAVES_OUT = (
    "The model leaves out: the cable's dynamics along and across its length "
    "(the catenary is quasi-static: no cable vibration, no travelling waves); "
    "friction in pulleys and drums and the winch's motor and current loop "
    "(a first-order velocity lag stands for them); cable creep and hysteresis; "
    "the frame's own flexibility (folded into an effective EA); the pulley "
    "and drum calibration of the real robots (values here are assumptions or "
    "rope makers' data, named in analysis/future_work.py); the image "
    "processing's own noise and failure modes (geometric camera); cable–cable "
    "and cable–platform contact (detected, not simulated). The cube is a "
    "stand-in, not a built robot. CoGiRo is CASPR's model of it (geometry, "
    "mass, inertia, force range), not measurements of the robot as built; its "
    "cables' stiffness and damping, winches and sensors are assumptions "
    "(robots/cogiro_caspr.yaml), and so are its camera, tag and goal (the "
    "rule for any robot)."
)


def discussion(r: Runs) -> list[str]:
    """A short discussion of each study, its numbers read from the runs
    (a study whose runs are missing is skipped)."""
    out = []
    keys = [
        f"acrobot/{e}_{v}"
        for e in POSE_ERROR_EXPERIMENTS
        for v in ("nominal", "real", *EFFECTS)
    ]
    if r.has(*keys):
        err = {k: 100 * r.m(k, "final_pose_error_m") for k in keys}
        gain = {
            x: max(
                abs(err[f"acrobot/{e}_{x}"] - err[f"acrobot/{e}_nominal"])
                for e in POSE_ERROR_EXPERIMENTS
            )
            for x in EFFECTS
        }
        top = max(gain, key=gain.get)
        out.append(
            "**ACROBOT made real.** With the robot as built in the truth and the "
            "paper's model in the controller, E1, E2, E4 end with the estimate "
            + ", ".join(
                f"{err[f'acrobot/{e}_real']:.1f} cm" for e in POSE_ERROR_EXPERIMENTS
            )
            + " from the true pose (nominal truth: "
            + ", ".join(
                f"{err[f'acrobot/{e}_nominal']:.1f} cm" for e in POSE_ERROR_EXPERIMENTS
            )
            + f"). The largest single effect is {top} (up to {gain[top]:.1f} cm); "
            + ", ".join(f"{x} {gain[x]:.2f} cm" for x in EFFECTS if x != top)
            + ". Each number is one seed of the model errors: differences of a "
            "few millimetres are within what another seed could give (not "
            "measured here), and the real truth moves E4's error down as well "
            "as E1's up, so the realistic effects do not simply add a bias."
        )
    keys = [f"cube/slack4_{m}" for m in ("none", "tca", "tda")]
    if r.has(*keys):
        k = "cube/slack4_tca"
        out.append(
            "**A fully-constrained CDPR.** On the cube, lengthening the top "
            "cables C1/C2 does not slacken them: the platform sinks and the "
            "slack moves at once to the antagonists ("
            + ", ".join(
                _slack_at_start(r, "cube/slack4_none")
                and [f"C{c}" for c in _slack_at_start(r, "cube/slack4_none")]
                or ["none"]
            )
            + " below τ_t at t = 0 with 4 cm). The TCA then shortens the cable "
            "that is low, and in a fully-constrained robot that raises the "
            "opposite cables' tensions instead of restoring the low one ("
            + _antagonism(r, k)
            + f"); the run ends {r.m(k, 'status')}"
            + (f" ({r.m(k, 'failure')})" if r.m(k, "failure") else "")
            + ". The TCA's premise, that a cable below τ_t is slack and "
            "shortening it makes it taut, holds on a suspended robot, where "
            "gravity is the antagonist; on a fully-constrained one a low "
            "tension can be the pose's tension distribution, and the TCA "
            "fights the other cables. The TDA-based correction, which asks "
            "for a whole tension distribution, ends "
            + r.m("cube/slack4_tda", "status")
            + (
                f" ({r.m('cube/slack4_tda', 'failure')})"
                if r.m("cube/slack4_tda", "failure")
                else ""
            )
            + ". "
            + _tda_story(r, "cube/slack4_tda")
        )
    keys = [
        "cogiro/sag_slack4_none",
        "cogiro/sag_slack4_tca",
        "cogiro/straight_slack4_tca",
    ]
    if r.has(*keys):
        k = "cogiro/sag_slack4_none"
        out.append(
            "**A large-scale CDPR with sagging cables.** On CoGiRo (CASPR's "
            "model) with 8 mm HMPE cables (0.04 kg/m), a cable given 4 cm of "
            "slack still pulls "
            + ", ".join(f"{v:.0f} N" for v in r.true_tension(k)[0, :2])
            + " with its own weight at the platform, far below τ_t = "
            f"{r.tau_t(k):.0f} N, so the TCA detects it as slack all the same "
            "and recovers it at "
            + fmt_value(r.recovery("cogiro/sag_slack4_tca"), " s")
            + " (straight cables: "
            + fmt_value(r.recovery("cogiro/straight_slack4_tca"), " s")
            + "). On a robot this size τ_t is set by the workspace and the "
            "sensors, not by the sag: the sag of a slack 10 m cable carries "
            "tens of newtons, the threshold hundreds."
        )
    return out or ["(the full study's runs are needed for the discussion)"]


def open_points(r: Runs) -> list[str]:
    """What the runs show that this study does not answer or that the
    simulator does not do yet, read from the runs."""
    points = []
    for e in POSE_ERROR_EXPERIMENTS:
        for x in EFFECTS:
            a, b = f"acrobot/{e}_{x}", f"acrobot/{e}_nominal"
            if r.has(a, b) and r.identical(a, b):
                points.append(
                    f"{a}: the {x} effect leaves the run bit for bit as the "
                    "nominal one: its errors are drawn (meta.json's "
                    "model_error_samples) but not applied by this version of "
                    "the plant or camera"
                )
    errors = sorted({p["error"] for p in r.physics.values() if "error" in p})
    for error in errors:
        points.append(f"check-physics could not run: {error}")
    for k in r.metrics:
        w = r.meta[k]["robot"].get("cable_mass_per_length_kg_per_m")
        if w and max(w) > 0:
            z = r.zero_tensions(k)
            if z["count"] > z["dynamic"]:
                points.append(
                    f"{k}: {z['count'] - z['dynamic']} sample(s) of a cable's "
                    "true tension are exactly 0 N although every cable has mass "
                    "and the damper does not explain them"
                )
            elif z["count"]:
                points.append(
                    f"{k}: {zero_text(z)}: the quasi-static catenary has no "
                    "model of a cable's dynamic slack, the damper's pull is "
                    "clamped at zero there"
                )
    return points


def report_text(r: Runs, rows: list[dict], settings: str, figures: list[Path]) -> str:
    lines = [
        "# The paper's future work, answered in simulation",
        "",
        f"Settings: {settings}. Generated by `cdpr-drake study future-work`; every "
        "verdict is computed from the run directories next to this file "
        "(analysis/future_work.py, FINDINGS). Each question and threshold was "
        "fixed before the runs were looked at; a threshold changed afterwards "
        "says so below its table.",
        "",
    ]
    for study in STUDIES:
        mine = [x for x in rows if x["study"] == study]
        lines += [
            f"## {TITLES[study]}",
            "",
            "| question | threshold (fixed in advance) | result | verdict |",
            "|---|---|---|---|",
        ]
        for x in mine:
            lines.append(
                f"| {x['question']} | {x['threshold']} | {x['result']} | "
                f"{x['verdict']} |"
            )
        changed = [x for x in mine if x["changed"]]
        lines.append("")
        for x in changed:
            lines.append(
                f"- Not fixed in advance: «{x['question']}» was {x['changed']}."
            )
        if study in ROBOT_CHANGED:
            lines.append(f"- {ROBOT_CHANGED[study]}")
        if changed or study in ROBOT_CHANGED:
            lines.append("")
        for p in figures:
            if p.stem.endswith(study):
                lines += [f"![{study}](figures/{p.name})", ""]
    lines += ["## Discussion", ""]
    for paragraph in discussion(r):
        lines += [paragraph, ""]
    lines += ["## Open points the runs show", ""]
    lines += [f"- {x}" for x in open_points(r)] or ["- none"]
    lines.append("")
    lines += ["## What the model leaves out", "", LEAVES_OUT, ""]
    return "\n".join(lines)


def analyse(out, settings: str = "") -> list[dict]:
    """Metrics, figures, summary.json, findings.json and report.md from the
    run directories in `out`. Returns the findings."""
    out = Path(out)
    r = Runs(out)
    write_json(out / "summary.json", r.metrics)
    rows = evaluate_findings(r)
    write_json(out / "findings.json", rows)
    write_json(out / "physics.json", r.physics)
    figures = write_figures(r, out / "figures") if r.metrics else []
    (out / "report.md").write_text(report_text(r, rows, settings, figures))
    return rows


def future_work(out="runs/future-work", quick=False, jobs=None, camera="geometric"):
    """Runs the three studies (module docstring) and writes the report.
    `quick`: three 2 s runs, for the tests. Returns the findings."""
    out = Path(out)
    start = time.perf_counter()
    common = [f"camera.mode={camera}", "record=false"]
    if quick:
        common.append("duration_s=2")
    run_study_runs(out, run_plan(quick), common, jobs)
    wall = time.perf_counter() - start
    settings = (
        f"{camera} camera{', quick (2 s runs)' if quick else ''}, "
        f"{math.ceil(wall)} s of wall time for the runs on {os.cpu_count()} cores"
    )
    return analyse(out, settings)
