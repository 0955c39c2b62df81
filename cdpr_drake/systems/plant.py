"""CablePlant: the platform as a free rigid body hanging from unilateral cables.

The cable law (docs/design.md, section 3): cables are massless, pulleys are
points. With d_i = |A_i B_i| and unstretched length l_i,

    τ_i = max(0, (EA_i / l_i)(d_i − l_i) + c_i ḋ_i)   if d_i > l_i,  else 0.

A cable pulls B_i towards A_i and never pushes; damping acts only while taut.
The platform obeys Newton-Euler's equations about its centre of mass under
gravity and the cable forces.

Why a LeafSystem of its own rather than MultibodyPlant: the only force element
is the cable, which has to be a Python callback either way, and one body needs
none of MultibodyPlant's machinery.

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

from cdpr_drake.model.kinematics import GRAVITY_W
from cdpr_drake.model.robot import Robot

NUM_STATES = 13  # [quat_WP (w x y z), p_WP, w_WP_W, v_WP_W]


PURE_PYTHON_ENV = "CDPR_DRAKE_PURE_PYTHON"


CORE_VERSION = 1  # the _cable_core.VERSION this code is written for


PARAMS_HEADER = 26  # robot constants before the cables in pack_robot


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


class CablePlant(LeafSystem):
    """The cable-suspended platform, continuous.

    State (13): q = [quat_WP (w, x, y, z), p_WP] and v = [w_WP_W, v_WP_W], the
    angular velocity of P and the velocity of P's origin, both in W (Drake's
    floating-body order). The quaternion is normalised wherever it is used.

    Input ports:
        cable_length (m): unstretched lengths l from the winches, m.
    Output ports:
        X_WP (RigidTransform): the true platform pose.
        V_WP_W (6): the true twist [ω; v] of P (origin) in W.
        tension (m): the true cable tensions, N.
        state (13): the state vector.

    `core` is "compiled" when the derivative and the tensions are computed by
    cdpr_drake.systems.cable_core, "python" when by `_dynamics` (see the module
    docstring); both give the same numbers to rounding.
    """

    def __init__(self, robot: Robot, gravity_W=GRAVITY_W):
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

    # --- setting and reading the state -------------------------------------

    def set_state(self, context, X_WP: RigidTransform, V_WP_W=None) -> None:
        context.SetContinuousState(make_state(X_WP, V_WP_W))

    # --- the physics --------------------------------------------------------

    def cable_tensions(self, x, l):
        """Tensions (list of m floats) for state x and unstretched lengths l."""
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

    def _dynamics(self, x, l, want_derivatives=True):
        """The reference derivative (list of 13) of state x at lengths l, or
        with want_derivatives=False the tensions (list of m). _cable_core.c
        computes the same, formula for formula."""
        qw, qx, qy, qz, px, py, pz, wx, wy, wz, vx, vy, vz = x
        n = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        qw, qx, qy, qz = qw * n, qx * n, qy * n, qz * n
        # R_WP from the unit quaternion.
        r00 = 1 - 2 * (qy * qy + qz * qz)
        r01 = 2 * (qx * qy - qz * qw)
        r02 = 2 * (qx * qz + qy * qw)
        r10 = 2 * (qx * qy + qz * qw)
        r11 = 1 - 2 * (qx * qx + qz * qz)
        r12 = 2 * (qy * qz - qx * qw)
        r20 = 2 * (qx * qz - qy * qw)
        r21 = 2 * (qy * qz + qx * qw)
        r22 = 1 - 2 * (qx * qx + qy * qy)
        # From P's origin to the CoM, in W.
        bx, by, bz = self._com
        cx = r00 * bx + r01 * by + r02 * bz
        cy = r10 * bx + r11 * by + r12 * bz
        cz = r20 * bx + r21 * by + r22 * bz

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
        apx = acx - (aly * cz - alz * cy) - (wy * wcz - wz * wcy)
        apy = acy - (alz * cx - alx * cz) - (wz * wcx - wx * wcz)
        apz = acz - (alx * cy - aly * cx) - (wx * wcy - wy * wcx)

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
            apx,
            apy,
            apz,
        ]

    def DoCalcTimeDerivatives(self, context, derivatives):
        # value() and EvalBasicVector() are views: the cheapest way from the
        # context to Python floats (CopyToVector and Eval copy first). The
        # views are taken anew at each call: the storage behind them belongs
        # to the context and may move.
        x = context.get_continuous_state_vector().value()
        l = self.cable_length_input.EvalBasicVector(context).value()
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
        core = self._core_plant
        if core is not None:
            core(self._params, x, l, None, self._tension)
            output.SetFromVector(self._tension)
            return
        output.SetFromVector(
            np.array(self._dynamics(x.tolist(), l.tolist(), want_derivatives=False))
        )

    # --- energy, for tests and reports --------------------------------------

    def energy(self, x, l) -> dict:
        """Kinetic, gravitational and elastic energy (J) of state x at lengths
        l. Elastic energy counts only stretched cables: ½ (EA/l)(d − l)²."""
        x = np.asarray(x, dtype=float)
        X_WP = pose_from_state(x)
        R = X_WP.rotation().matrix()
        w, v = x[7:10], x[10:13]
        c_W = R @ self.robot.p_PScm
        v_cm = v + np.cross(w, c_W)
        w_P = R.T @ w
        kinetic = 0.5 * self._mass * v_cm @ v_cm + 0.5 * w_P @ self.robot.I_Scm_P @ w_P
        gravity = -self._mass * self.gravity_W @ (X_WP.translation() + c_W)
        p_WB = X_WP.translation() + self.robot.p_PB @ R.T
        d = np.linalg.norm(p_WB - self.robot.p_WA, axis=1)
        stretch = np.maximum(d - np.asarray(l), 0.0)
        elastic = 0.5 * np.sum(self.robot.EA / np.asarray(l) * stretch**2)
        return {"kinetic": kinetic, "gravity": gravity, "elastic": elastic}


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
    q = q / np.linalg.norm(q)
    return RigidTransform(RotationMatrix(Quaternion(q)), np.asarray(x[4:7]))
