"""CablePlant: the platform as a free rigid body hanging from unilateral cables.

The cable law (docs/notes.md, section 3): cables are massless, pulleys are
points. With d_i = |A_i B_i| and unstretched length l_i,

    τ_i = max(0, (EA_i / l_i)(d_i − l_i) + c_i ḋ_i)   if d_i > l_i,  else 0.

A cable pulls B_i towards A_i and never pushes; damping acts only while taut.
The platform obeys Newton-Euler's equations about its centre of mass under
gravity and the cable forces.

Why a LeafSystem of its own rather than MultibodyPlant: the only force element
is the cable, which has to be a Python callback either way, and one body needs
none of MultibodyPlant's machinery.

The robot as built (model/robot.py: swivel pulleys, heavy cables, the winch's
calibration) has a second cable law, used when the robot gives any of it
(`CablePlant.real`; the paper's model, as on ACROBOT's file, keeps the one
above, operation for operation). Per cable, the drum has paid out
l_true = drum_scale · l + length_offset from the pulley's entry point F_i;
the cable wraps its swivel pulley by β_i and leaves it at C_i
(model/pulleys.py, Pott's pulley kinematics), with d_i = |C_i B_i| and the
path D_i = r_i β_i + d_i. A massless cable pulls B_i along C_i − B_i with

    τ_i = max(0, (EA_i / l_true)(D_i − l_true) + c_i ḋ_i)   if D_i > l_true,

ḋ_i = u_CB · v_WBi (the path's rate: the arc adds nothing to first order). A
heavy cable (mass μ_i per length, w_i = μ_i g) hangs as the elastic
catenary from C_i to B_i (model/catenary.py, Irvine): its end forces solve
Irvine's two equations by Newton's method, warm-started from the cable's
last solution, and it pulls B_i with −(H ê + V_B ẑ), ê the horizontal unit
from C_i towards B_i, at the tension τ_B = √(H² + V_B²) (at C, the winch's
end: √(H² + V_C²)). Damping adds −c_i s_i ḋ_i u_CB (along the chord,
where ḋ_i is measured, so that it only takes energy away) and c_i s_i ḋ_i
to both tensions, never making the cable push; s_i = k_i l_true / EA_i,
k_i the span's stiffness along its chord (catenary.chord_stiffness), is 1
for a straight cable and small for a sagging one, whose chord moves with
little strain: the damper is in the cable's material, a Kelvin–Voigt
cable, as the massless cable's is. A heavy cable pulls with its own weight
even when its chord is shorter than l_true: slack is a tension at B_i
below a threshold, not zero. The catenary's plane is vertical: a
plant with heavy cables takes gravity along −z. The pulley's exit point is
found from the chord C_i B_i; a sagging cable leaves the pulley at an angle
to it, which moves the exit point by r_i times that angle (a fraction of a
millimetre on a large robot), not modelled.

The derivative is computed twice over (speed). `_dynamics` below is
the readable reference, in scalar Python on purpose: for 3-vectors, numpy's
per-call overhead (dozens of calls per evaluation) costs several times the
arithmetic itself. When the C extension `cdpr_drake.systems.cable_core` was
built at install time (it needs a C compiler and Python's headers), the
same formulas run there instead, at close to the cost of a Python system
that does nothing but the same I/O (`cdpr-drake bench`, floor). Without it,
or with the environment variable CDPR_DRAKE_PURE_PYTHON=1 when the system is
built, the plant runs `_dynamics`; `CablePlant.core` says which.
"""

import array
import importlib
import math
import os

import numpy as np
from pydrake.common.eigen_geometry import Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from cdpr_drake.model.catenary import chord_stiffness, solve_span, span_energy
from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.pulleys import pulley_exit
from cdpr_drake.model.robot import Robot

NUM_STATES = 13  # [quat_WP (w x y z), p_WP, w_WP_W, v_WP_W]


PURE_PYTHON_ENV = "CDPR_DRAKE_PURE_PYTHON"


CORE_VERSION = 1  # the _cable_core.VERSION this code is written for


PARAMS_HEADER = 26  # robot constants before the cables in pack_robot


REAL_VERSION = 1  # the _cable_core.REAL_VERSION of the robot-as-built law
PER_CABLE_REAL = 16  # per cable in pack_real_robot


def compiled_core():
    """The compiled module cdpr_drake.systems.cable_core, or None when it was not
    built (no C compiler at install time), is a stale build of another
    version, or CDPR_DRAKE_PURE_PYTHON is set (to anything but "" or "0")."""
    if os.environ.get(PURE_PYTHON_ENV, "") not in ("", "0"):
        return None
    try:
        _cable_core = importlib.import_module("cdpr_drake.systems.cable_core")
    except ImportError:
        return None
    if getattr(_cable_core, "VERSION", None) != CORE_VERSION:
        return None
    return _cable_core


def core_function(name: str):
    """The compiled core's function `name`, or None: no core (see
    compiled_core), or a build from before that function, so that the
    caller runs its Python reference."""
    return getattr(compiled_core(), name, None)


def packed_pose(X: RigidTransform) -> np.ndarray:
    """X as the compiled core reads a constant pose (12): R row-major, then
    p. (A pose that changes every call goes as GetAsMatrix34().T, a view.)"""
    M = X.GetAsMatrix34()
    return np.concatenate([M[:, 0:3].ravel(), M[:, 3]])


def pack_robot(robot: Robot, gravity_W=GRAVITY_W) -> np.ndarray:
    """The robot's constants as one float64 array, in the layout that
    _cable_core.plant reads: [m, mass, p_PScm (3), I_Scm_P (9, row-major),
    its inverse (9), gravity (3)], then per cable [A_i (3), B_i (3), EA_i,
    c_i]. Packed once so that each call passes one buffer."""
    cables = np.column_stack([robot.p_WA, robot.p_PB, robot.EA, robot.damping])
    params = np.concatenate(
        [
            [robot.num_cables, robot.mass],
            robot.p_PScm,
            np.asarray(robot.I_Scm_P).ravel(),
            np.linalg.inv(robot.I_Scm_P).ravel(),
            np.asarray(gravity_W, dtype=float),
            cables.ravel(),
        ]
    )
    assert params.size == PARAMS_HEADER + 8 * robot.num_cables
    return np.ascontiguousarray(params, dtype=float)


def pack_real_robot(robot: Robot, gravity_W=GRAVITY_W) -> np.ndarray:
    """The robot as built, for _cable_core.plant_real: pack_robot's header,
    then per cable [F_i (3, in W), B_i (3, in P), EA_i, c_i, r_i, e_i (3),
    w_i (N/m), drum_scale_i, length_offset_i, 0]."""
    g = np.asarray(gravity_W, dtype=float)
    w = robot.cable_mass_per_length * _weight_per_mass(robot, g)
    cables = np.column_stack(
        [
            robot.p_WF,
            robot.p_PB,
            robot.EA,
            robot.damping,
            robot.pulley_radius,
            robot.pulley_axis_W,
            w,
            robot.drum_scale,
            robot.length_offset,
            np.zeros(robot.num_cables),
        ]
    )
    header = pack_robot(robot, g)[:PARAMS_HEADER]
    params = np.concatenate([header, cables.ravel()])
    assert params.size == PARAMS_HEADER + PER_CABLE_REAL * robot.num_cables
    return np.ascontiguousarray(params, dtype=float)


def _weight_per_mass(robot: Robot, gravity_W) -> float:
    """g for the catenaries: −g_z, refusing gravity off the vertical where a
    cable is heavy (the catenary hangs in a vertical plane)."""
    if robot.has_sag and (gravity_W[0] != 0.0 or gravity_W[1] != 0.0):
        raise ValueError(
            "CablePlant: heavy cables (cable_mass_per_length_kg_per_m) need "
            f"gravity along -z, got {list(gravity_W)}"
        )
    return float(-gravity_W[2])


class CablePlant(LeafSystem):
    """The cable-suspended platform, continuous.

    State (13): q = [quat_WP (w, x, y, z), p_WP] and v = [w_WP_W, v_WP_W], the
    angular velocity of P and the velocity of P's origin, both in W (Drake's
    floating-body order). The quaternion is normalised wherever it is used.

    Input ports:
        cable_length (m): unstretched lengths l from the winches, m (the
            lengths they count: drum_scale and length_offset turn them
            into what the drums paid out).
    Output ports:
        X_WP (RigidTransform): the true platform pose.
        V_WP_W (6): the true twist [ω; v] of P (origin) in W.
        tension (m): the true cable tensions at the platform's anchor
            points B_i, N.
        state (13): the state vector.
        tension_winch (m): the tensions at the winch's end of each cable
            (where it leaves its pulley), N: `tension` but for a heavy
            cable's weight.
        tension_sensed (m): the tensions where the robot's tension sensors
            are (robot.tension_sensor.location): `tension` ("anchor") or
            `tension_winch` ("winch"), N.

    `core` is "compiled" when the derivative and the tensions are computed by
    cdpr_drake.systems.cable_core, "python" when by `_dynamics` (see the module
    docstring); both give the same numbers to rounding. `real` is True when
    the robot as built has its own cable law (the module docstring), whose
    Python reference is `_dynamics_real`: by default when the robot gives any
    of it; `as_built=True` runs that law on any robot (on the paper's model
    it gives the paper's law's numbers to rounding).
    """

    def __init__(self, robot: Robot, gravity_W=GRAVITY_W, as_built=None):
        super().__init__()
        self.robot = robot
        self.gravity_W = np.asarray(gravity_W, dtype=float)
        m = robot.num_cables
        self._m = m
        # Plain Python floats for the scalar derivative below.
        self._A = robot.p_WA.tolist()
        self._B = robot.p_PB.tolist()
        self._EA = robot.EA.tolist()
        self._c = robot.damping.tolist()
        # One flat tuple per cable, for the loop in _dynamics.
        self._cables = [
            (*a, *b, ea, c)
            for a, b, ea, c in zip(self._A, self._B, self._EA, self._c, strict=True)
        ]
        self._mass = float(robot.mass)
        self._com = robot.p_PScm.tolist()
        self._I = robot.I_Scm_P.tolist()
        self._Iinv = np.linalg.inv(robot.I_Scm_P).tolist()
        self._g = self.gravity_W.tolist()
        # The compiled core: the constants packed once, and the outputs
        # preallocated, so that a call creates no Python object.
        # The buffers belong to the system, not to a context: one CablePlant
        # is not to be evaluated from two threads at once (every run here
        # builds its own diagram).
        core = compiled_core()
        self.core = "python" if core is None else "compiled"
        self._core_plant = None if core is None else core.plant
        # array.array rather than numpy: its buffer is cheaper to request.
        # The outputs stay numpy arrays, which SetFromVector takes faster
        # than an array.array.
        self._params = array.array("d", pack_robot(robot, self.gravity_W))
        self._xdot = np.zeros(NUM_STATES)
        self._tension = np.zeros(m)

        x0 = np.zeros(NUM_STATES)
        x0[0] = 1.0  # identity quaternion, at rest at the origin. All 13 are declared
        # "misc" states so that implicit integrators need no q̇ ↔ v map.
        state_index = self.DeclareContinuousState(BasicVector(x0), 0, 0, NUM_STATES)
        self.cable_length_input = self.DeclareVectorInputPort("cable_length", m)
        self.X_WP_output = self.DeclareAbstractOutputPort(
            "X_WP",
            lambda: AbstractValue.Make(RigidTransform()),
            self._calc_X_WP,
            prerequisites_of_calc={self.xc_ticket()},
        )
        self.V_WP_W_output = self.DeclareVectorOutputPort(
            "V_WP_W", 6, self._calc_V_WP_W, prerequisites_of_calc={self.xc_ticket()}
        )
        self.tension_output = self.DeclareVectorOutputPort(
            "tension", m, self._calc_tension
        )
        self.state_output = self.DeclareStateOutputPort("state", state_index)
        self.tension_winch_output = self.DeclareVectorOutputPort(
            "tension_winch", m, self._calc_tension_winch
        )
        self.tension_sensed_output = self.DeclareVectorOutputPort(
            "tension_sensed",
            m,
            self._calc_tension_winch
            if robot.tension_sensor.location == "winch"
            else self._calc_tension,
        )
        self._init_real(robot, core, as_built)

    def _init_real(self, robot: Robot, core, as_built) -> None:
        """The robot-as-built law's constants, if the robot has one (or if
        as_built says so: True runs that law on any robot, for tests and
        benchmarks; False refuses a robot that needs it)."""
        self.real = not robot.is_ideal if as_built is None else bool(as_built)
        if as_built is False and not robot.is_ideal:
            raise ValueError(
                f"CablePlant: robot {robot.name} has pulleys, heavy cables or a "
                "winch calibration; as_built=False cannot simulate them"
            )
        self._real_plant = None
        # Built on every plant, for cable_forces and energy (real or not).
        g = _weight_per_mass(robot, self.gravity_W)
        self._real_cables = [
            (*f, *b, ea, c, r, *e, mu * g, scale, offset)
            for f, b, ea, c, r, e, mu, scale, offset in zip(
                robot.p_WF.tolist(),
                robot.p_PB.tolist(),
                self._EA,
                self._c,
                robot.pulley_radius.tolist(),
                robot.pulley_axis_W.tolist(),
                robot.cable_mass_per_length.tolist(),
                robot.drum_scale.tolist(),
                robot.length_offset.tolist(),
                strict=True,
            )
        ]
        # Each heavy cable's last (H, V_C), Newton's warm start; NaN: none.
        self._warm = array.array("d", [math.nan] * (2 * self._m))
        self._real_params = array.array("d", pack_real_robot(robot, self.gravity_W))
        self._tension_winch = np.zeros(self._m)
        real_core = getattr(core, "REAL_VERSION", None) == REAL_VERSION
        if self.real and real_core:
            self._real_plant = core.plant_real

    # --- setting and reading the state -------------------------------------

    def set_state(self, context, X_WP: RigidTransform, V_WP_W=None) -> None:
        context.SetContinuousState(make_state(X_WP, V_WP_W))

    # --- the physics --------------------------------------------------------

    def cable_tensions(self, x, l):
        """Tensions at B_i (list of m floats) for state x and the winches'
        lengths l."""
        if self.real:
            return self.real_tensions(x, l)[0]
        if self._core_plant is None:
            return self._dynamics(x, l, want_derivatives=False)
        tension = np.empty(self._m)
        self._core_plant(
            self._params,
            np.ascontiguousarray(x, dtype=float),
            np.ascontiguousarray(l, dtype=float),
            None,
            tension,
        )
        return tension.tolist()

    def derivatives(self, x, l) -> np.ndarray:
        """The state derivative (13) at state x and the winches' lengths l,
        by the law and the core the plant simulates with."""
        x = np.ascontiguousarray(x, dtype=float)
        l = np.ascontiguousarray(l, dtype=float)
        if self.real:
            return np.array(self._real_derivatives(x, l))
        if self._core_plant is not None:
            xdot = np.empty(NUM_STATES)
            self._core_plant(self._params, x, l, xdot, None)
            return xdot
        return np.array(self._dynamics(x.tolist(), l.tolist()))

    def _dynamics(self, x, l, want_derivatives=True):
        """The reference derivative (list of 13) of state x at lengths l, or
        with want_derivatives=False the tensions (list of m). _cable_core.c
        computes the same, formula for formula."""
        _, _, _, _, px, py, pz, wx, wy, wz, vx, vy, vz = x
        q, R, p_cm = self._pose(x)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        cx, cy, cz = p_cm

        tensions = []
        fx = fy = fz = 0.0  # net cable force
        tx = ty = tz = 0.0  # net cable torque about the CoM
        for (ax, ay, az, bx, by, bz, EA, c), li in zip(self._cables, l, strict=True):
            rx = r00 * bx + r01 * by + r02 * bz  # p_PBi in W
            ry = r10 * bx + r11 * by + r12 * bz
            rz = r20 * bx + r21 * by + r22 * bz
            dx = px + rx - ax
            dy = py + ry - ay
            dz = pz + rz - az
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d <= li:
                tensions.append(0.0)
                continue
            ux, uy, uz = dx / d, dy / d, dz / d
            # ḋ = u · v_WBi, with v_WBi = v + ω × r.
            d_dot = (
                ux * (vx + wy * rz - wz * ry)
                + uy * (vy + wz * rx - wx * rz)
                + uz * (vz + wx * ry - wy * rx)
            )
            tau = EA / li * (d - li) + c * d_dot
            if tau <= 0.0:  # damping may not make a cable push
                tensions.append(0.0)
                continue
            tensions.append(tau)
            if want_derivatives:
                gx, gy, gz = -tau * ux, -tau * uy, -tau * uz
                fx += gx
                fy += gy
                fz += gz
                ex, ey, ez = rx - cx, ry - cy, rz - cz
                tx += ey * gz - ez * gy
                ty += ez * gx - ex * gz
                tz += ex * gy - ey * gx
        if not want_derivatives:
            return tensions

        return self._rigid_body(q, R, p_cm, x[7:], (fx, fy, fz), (tx, ty, tz))

    def DoCalcTimeDerivatives(self, context, derivatives):
        # value() and EvalBasicVector() are views: the cheapest way from the
        # context to Python floats (CopyToVector and Eval copy first). The
        # views are taken anew at each call: the storage behind them belongs
        # to the context and may move.
        x = context.get_continuous_state_vector().value()
        l = self.cable_length_input.EvalBasicVector(context).value()
        if self.real:
            derivatives.SetFromVector(self._real_derivatives(x, l))
            return
        core = self._core_plant
        if core is not None:
            # The core reads the views in place and writes the preallocated
            # _xdot; SetFromVector copies it into Drake's storage, which is
            # cheaper than fetching a writable view of it through the bindings.
            core(self._params, x, l, self._xdot, None)
            derivatives.SetFromVector(self._xdot)
            return
        derivatives.SetFromVector(np.array(self._dynamics(x.tolist(), l.tolist())))

    def _calc_X_WP(self, context, value):
        x = context.get_continuous_state_vector().CopyToVector()
        value.set_value(pose_from_state(x))

    def _calc_V_WP_W(self, context, output: BasicVector):
        x = context.get_continuous_state_vector().CopyToVector()
        output.SetFromVector(x[7:13])

    def _calc_tension(self, context, output: BasicVector):
        x = context.get_continuous_state_vector().value()
        l = self.cable_length_input.EvalBasicVector(context).value()
        if self.real:
            output.SetFromVector(self.real_tensions(x, l)[0])
            return
        core = self._core_plant
        if core is not None:
            core(self._params, x, l, None, self._tension)
            output.SetFromVector(self._tension)
            return
        output.SetFromVector(
            np.array(self._dynamics(x.tolist(), l.tolist(), want_derivatives=False))
        )

    def _calc_tension_winch(self, context, output: BasicVector):
        x = context.get_continuous_state_vector().value()
        l = self.cable_length_input.EvalBasicVector(context).value()
        if self.real:
            output.SetFromVector(self.real_tensions(x, l)[1])
            return
        self._calc_tension(context, output)

    # --- the robot as built ---------------------------------------------------

    def _real_derivatives(self, x, l) -> np.ndarray:
        core = self._real_plant
        if core is not None:
            core(self._real_params, x, l, self._warm, self._xdot, None, None)
            return self._xdot
        return np.array(self._dynamics_real(x.tolist(), l.tolist()))

    def real_tensions(self, x, l) -> tuple[np.ndarray, np.ndarray]:
        """(at B_i, at the winch) for state x and the winches' lengths l, by
        the robot-as-built law."""
        x = np.ascontiguousarray(x, dtype=float)
        l = np.ascontiguousarray(l, dtype=float)
        core = self._real_plant
        if core is not None:
            tension, winch = np.empty(self._m), np.empty(self._m)
            core(self._real_params, x, l, self._warm, None, tension, winch)
            return tension, winch
        tension, winch = self._dynamics_real(
            x.tolist(), l.tolist(), want_derivatives=False
        )
        return np.array(tension), np.array(winch)

    def cable_forces(self, x, l) -> list[tuple]:
        """Per cable, (p_WB, f_B, p_WC, τ_B, τ_winch): the anchor point, the
        force the cable pulls it with (W), its exit point from the pulley and
        the two end tensions, by the robot-as-built law (the paper's on an
        ideal robot): for the physics check and the tests."""
        return self._dynamics_real(
            [float(v) for v in x], [float(v) for v in l], want_derivatives=None
        )

    def _dynamics_real(self, x, l, want_derivatives=True):
        """The robot-as-built law's reference derivative (list of 13) of
        state x at the winches' lengths l; with want_derivatives=False the
        tensions at B_i and at the winch (two lists of m), with None
        cable_forces' list. _cable_core.c's plant_real computes the same,
        formula for formula."""
        _, _, _, _, px, py, pz, wx, wy, wz, vx, vy, vz = x
        q, R, p_cm = self._pose(x)
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        cx, cy, cz = p_cm

        tensions, winch, forces = [], [], []
        fx = fy = fz = 0.0
        tx = ty = tz = 0.0
        warm = self._warm
        for i, (cable, li) in enumerate(zip(self._real_cables, l, strict=True)):
            (ax, ay, az, bx, by, bz, EA, c, r, ex, ey, ez, w, scale, offset) = cable
            rx = r00 * bx + r01 * by + r02 * bz  # p_PBi in W
            ry = r10 * bx + r11 * by + r12 * bz
            rz = r20 * bx + r21 * by + r22 * bz
            Bx, By, Bz = px + rx, py + ry, pz + rz
            lt = scale * li + offset  # what the drum paid out from F_i
            Cx, Cy, Cz, beta = pulley_exit((ax, ay, az), (ex, ey, ez), r, (Bx, By, Bz))
            dx, dy, dz = Bx - Cx, By - Cy, Bz - Cz
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            arc = r * beta
            inv_d = 1.0 / d if d > 0.0 else 0.0
            ux, uy, uz = dx * inv_d, dy * inv_d, dz * inv_d
            d_dot = (
                ux * (vx + wy * rz - wz * ry)
                + uy * (vy + wz * rx - wx * rz)
                + uz * (vz + wx * ry - wy * rx)
            )
            taut = not (arc + d <= lt)  # NaN takes the C core's branch
            if w == 0.0:
                tau = EA / lt * (arc + d - lt) + c * d_dot if taut else 0.0
                if not tau > 0.0:  # slack, or damping would make it push
                    tau = 0.0
                tau_w = tau
                gx, gy, gz = -tau * ux, -tau * uy, -tau * uz
            elif not lt < math.inf:  # a broken cable: no span at all
                tau = tau_w = gx = gy = gz = 0.0
            else:
                h = math.sqrt(dx * dx + dy * dy)
                guess = (warm[2 * i], warm[2 * i + 1])
                span = solve_span(h, dz, lt, EA, w, arc, guess)
                warm[2 * i], warm[2 * i + 1] = span.H, span.V_C
                H, V_B = span.H, span.V_C + w * span.L
                tau = math.sqrt(H * H + V_B * V_B)
                tau_w = math.sqrt(H * H + span.V_C * span.V_C)
                gx, gy = (-H * dx / h, -H * dy / h) if h > 0.0 else (0.0, 0.0)
                gz = -V_B
                # Damping of the cable's strain rate along the chord, where
                # ḋ is measured (so it only takes energy), c scaled by the
                # span's chord stiffness over EA/l_true: a sagging chord
                # moves with little strain. Never making the cable push.
                k = chord_stiffness(span, h, dz, lt, EA, w, arc)
                damp = c * (k * lt / EA) * d_dot
                if tau + damp < 0.0:
                    damp = -tau
                gx, gy, gz = gx - damp * ux, gy - damp * uy, gz - damp * uz
                tau_w = max(tau_w + damp, 0.0)
                tau = tau + damp
            tensions.append(tau)
            winch.append(tau_w)
            if want_derivatives is None:
                forces.append(((Bx, By, Bz), (gx, gy, gz), (Cx, Cy, Cz), tau, tau_w))
            fx += gx
            fy += gy
            fz += gz
            ex_, ey_, ez_ = rx - cx, ry - cy, rz - cz
            tx += ey_ * gz - ez_ * gy
            ty += ez_ * gx - ex_ * gz
            tz += ex_ * gy - ey_ * gx
        if want_derivatives is None:
            return forces
        if not want_derivatives:
            return tensions, winch
        return self._rigid_body(q, R, p_cm, x[7:], (fx, fy, fz), (tx, ty, tz))

    def _pose(self, x):
        """The unit quaternion of state x, R_WP from it (row-major, 9) and
        the vector from P's origin to the CoM in W: where both cable laws
        start."""
        qw, qx, qy, qz = x[:4]
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
        R = (
            1 - 2 * (qy * qy + qz * qz),
            2 * (qx * qy - qz * qw),
            2 * (qx * qz + qy * qw),
            2 * (qx * qy + qz * qw),
            1 - 2 * (qx * qx + qz * qz),
            2 * (qy * qz - qx * qw),
            2 * (qx * qz - qy * qw),
            2 * (qy * qz + qx * qw),
            1 - 2 * (qx * qx + qy * qy),
        )
        bx, by, bz = self._com
        c = (
            R[0] * bx + R[1] * by + R[2] * bz,
            R[3] * bx + R[4] * by + R[5] * bz,
            R[6] * bx + R[7] * by + R[8] * bz,
        )
        return (qw, qx, qy, qz), R, c

    def _rigid_body(self, q, R, c, twist, f, t) -> list:
        """Newton-Euler for the net cable force f and torque t about the CoM
        (in W): the state derivative, where both cable laws end."""
        qw, qx, qy, qz = q
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = R
        cx, cy, cz = c
        wx, wy, wz, vx, vy, vz = twist
        fx, fy, fz = f
        tx, ty, tz = t
        # Euler's equation in P: I ω̇ = τ − ω × I ω.
        I, Iinv = self._I, self._Iinv
        ox = r00 * wx + r10 * wy + r20 * wz  # ω in P
        oy = r01 * wx + r11 * wy + r21 * wz
        oz = r02 * wx + r12 * wy + r22 * wz
        hx = I[0][0] * ox + I[0][1] * oy + I[0][2] * oz
        hy = I[1][0] * ox + I[1][1] * oy + I[1][2] * oz
        hz = I[2][0] * ox + I[2][1] * oy + I[2][2] * oz
        mx = r00 * tx + r10 * ty + r20 * tz - (oy * hz - oz * hy)
        my = r01 * tx + r11 * ty + r21 * tz - (oz * hx - ox * hz)
        mz = r02 * tx + r12 * ty + r22 * tz - (ox * hy - oy * hx)
        ax_ = Iinv[0][0] * mx + Iinv[0][1] * my + Iinv[0][2] * mz
        ay_ = Iinv[1][0] * mx + Iinv[1][1] * my + Iinv[1][2] * mz
        az_ = Iinv[2][0] * mx + Iinv[2][1] * my + Iinv[2][2] * mz
        alx = r00 * ax_ + r01 * ay_ + r02 * az_  # ω̇ in W
        aly = r10 * ax_ + r11 * ay_ + r12 * az_
        alz = r20 * ax_ + r21 * ay_ + r22 * az_
        # Newton at the CoM, then back to P's origin:
        # a_Po = a_cm − ω̇ × c − ω × (ω × c).
        inv_m = 1.0 / self._mass
        g = self._g
        acx = fx * inv_m + g[0]
        acy = fy * inv_m + g[1]
        acz = fz * inv_m + g[2]
        wcx = wy * cz - wz * cy
        wcy = wz * cx - wx * cz
        wcz = wx * cy - wy * cx
        # q̇ = ½ [0; ω_W] ⊗ q for an angular velocity expressed in W.
        return [
            -0.5 * (wx * qx + wy * qy + wz * qz),
            0.5 * (wx * qw + wy * qz - wz * qy),
            0.5 * (wy * qw + wz * qx - wx * qz),
            0.5 * (wz * qw + wx * qy - wy * qx),
            vx,
            vy,
            vz,
            alx,
            aly,
            alz,
            acx - (aly * cz - alz * cy) - (wy * wcz - wz * wcy),
            acy - (alz * cx - alx * cz) - (wz * wcx - wx * wcz),
            acz - (alx * cy - aly * cx) - (wx * wcy - wy * wcx),
        ]

    # --- energy, for tests and reports --------------------------------------

    def energy(self, x, l) -> dict:
        """Kinetic, gravitational and elastic energy (J) of state x at lengths
        l. Elastic energy counts only stretched cables: ½ (EA/l)(d − l)².
        On a robot as built, "elastic" is the cables' potential energy: the
        stretch of the path r β + d of a massless cable, a heavy cable's
        strain and weight (span_energy) plus its wrapped arc's strain."""
        x = np.asarray(x, dtype=float)
        if self.real:
            return self._energy_real(x, l)
        energy = self._energy_platform(x)
        X_WP = pose_from_state(x)
        p_WB = X_WP.translation() + self.robot.p_PB @ X_WP.rotation().matrix().T
        d = np.linalg.norm(p_WB - self.robot.p_WA, axis=1)
        stretch = np.maximum(d - np.asarray(l), 0.0)
        energy["elastic"] = 0.5 * np.sum(self.robot.EA / np.asarray(l) * stretch**2)
        return energy

    def _energy_real(self, x, l) -> dict:
        platform = self._energy_platform(x)
        forces = self.cable_forces(x, l)
        cables = 0.0
        for cable, (p_WB, _, p_WC, _, _), li in zip(
            self._real_cables, forces, l, strict=True
        ):
            (ax, ay, az, _, _, _, EA, _, r, ex, ey, ez, w, scale, offset) = cable
            lt = scale * float(li) + offset
            _, _, _, beta = pulley_exit((ax, ay, az), (ex, ey, ez), r, p_WB)
            arc = r * beta
            dx, dy, dz = (p_WB[k] - p_WC[k] for k in range(3))
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if w == 0.0:
                stretch = max(arc + d - lt, 0.0)
                cables += 0.5 * EA / lt * stretch * stretch
                continue
            if not lt < math.inf:
                continue
            span = solve_span(math.sqrt(dx * dx + dy * dy), dz, lt, EA, w, arc)
            T_C = span.tension_C()
            # The arc: strain under T_C, weight at the exit's height.
            arc0 = lt - span.L
            cables += span_energy(span, EA, w, p_WC[2])
            cables += T_C * T_C * arc0 / (2.0 * EA) + w * arc0 * p_WC[2]
        platform["elastic"] = cables
        return platform

    def _energy_platform(self, x) -> dict:
        """The platform's kinetic and gravitational energy (J) at state x."""
        X_WP = pose_from_state(x)
        R = X_WP.rotation().matrix()
        w, v = x[7:10], x[10:13]
        c_W = R @ self.robot.p_PScm
        v_cm = v + np.cross(w, c_W)
        w_P = R.T @ w
        kinetic = 0.5 * self._mass * v_cm @ v_cm + 0.5 * w_P @ self.robot.I_Scm_P @ w_P
        gravity = -self._mass * self.gravity_W @ (X_WP.translation() + c_W)
        return {"kinetic": kinetic, "gravity": gravity}


def make_state(X_WP: RigidTransform, V_WP_W=None) -> np.ndarray:
    """The plant's state vector for pose X_WP and twist V_WP_W ([ω; v] in W)."""
    q = X_WP.rotation().ToQuaternion()
    x = np.zeros(NUM_STATES)
    x[0:4] = [q.w(), q.x(), q.y(), q.z()]
    x[4:7] = X_WP.translation()
    if V_WP_W is not None:
        x[7:13] = V_WP_W
    return x


def pose_from_state(x) -> RigidTransform:
    q = np.asarray(x[0:4], dtype=float)
    q = q / math.sqrt(float(q @ q))  # np.linalg.norm's sum, without its dispatch
    return RigidTransform(RotationMatrix(Quaternion(q)), np.asarray(x[4:7]))
