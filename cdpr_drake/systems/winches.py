"""The winches: commanded cable velocities in, unstretched cable lengths out.

Paper Fig. 4, block "Winches". Each winch rolls its cable in or out at the
commanded rate; the unstretched length l_i is what the cable law (docs/notes.md,
section 3) uses. Positive l̇ lengthens a cable (docs/notes.md, section 2).
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.systems.primitives import Demultiplexer

from cdpr_drake.common.errors import (
    ConfigError,
    non_negative_number,
    positive_number,
    whole_number,
)
from cdpr_drake.model.robot import Robot
from cdpr_drake.systems.plant import compiled_core


class Winches(LeafSystem):
    """m winches with a velocity limit, an acceleration limit and an optional
    first-order velocity loop. Continuous.

    Input port:
      cable_velocity_command (m): commanded l̇_c, m/s, positive lengthens.
    Output ports:
      cable_length (m): unstretched cable lengths l, m.
      cable_velocity (m): cable velocities l̇, m/s.
      state (2m, or m with T = 0): the state, [l; l̇] or l (see
        add_cable_length_feed).

    Model, with u = clip(l̇_c, ±v_max):

      T > 0, state x = [l (m); l̇ (m)]:
          dl/dt = l̇
          dl̇/dt = clip((u − l̇) / T, ±a_max)
      T = 0, state x = l (m):
          dl/dt = u

    With T = 0 the velocity is the command itself, so there is no state to
    limit the acceleration of and a_max is ignored; cable_velocity is then u,
    which is the one output with direct feedthrough from the input. With
    T > 0 both outputs are state, so the winches break algebraic loops.

    Parameters (defaults in WinchConfig, model/robot.py): max_velocity (m/s, 0.5),
    max_acceleration (m/s², 5.0), time_constant T (s, 0.1). Either limit may
    be math.inf. initial_lengths (m,) is the default l (zeros if None; set real
    lengths with set_lengths or here before simulating, since the cable law
    divides by l); the default l̇ is 0.

    `core` is "compiled" when the derivative is computed by
    cdpr_drake.systems.cable_core, "python" when by the scalar Python reference in
    DoCalcTimeDerivatives (CDPR_DRAKE_PURE_PYTHON=1 at construction forces
    it; see systems/plant.py).
    """

    def __init__(
        self,
        num_cables: int,
        max_velocity: float,
        max_acceleration: float,
        time_constant: float,
        initial_lengths=None,
    ):
        super().__init__()
        # The checks of a winch made without a robot (robot.winch has its own).
        m = whole_number(num_cables, "num_cables", minimum=1)
        self._v_max = positive_number(max_velocity, "max_velocity", allow_infinity=True)
        self._a_max = positive_number(
            max_acceleration, "max_acceleration", allow_infinity=True
        )
        self._T = non_negative_number(time_constant, "time_constant")
        self._m = m
        self._has_velocity_state = self._T > 0
        l0 = (
            np.zeros(m)
            if initial_lengths is None
            else _lengths(initial_lengths, m, "initial_lengths")
        )

        core = compiled_core()
        self.core = "python" if core is None else "compiled"
        self._core_winches = None if core is None else core.winches
        # Preallocated: the compiled core writes here at each call;
        # like CablePlant's, it belongs to the system, not to a context.
        self._xdot = np.zeros(2 * m if self._has_velocity_state else m)

        x0 = np.zeros(2 * m if self._has_velocity_state else m)
        x0[:m] = l0
        # The model vector is the default state of every new context.
        state_index = self.DeclareContinuousState(BasicVector(x0))
        self.state_output = self.DeclareStateOutputPort("state", state_index)

        self.cable_velocity_command_input = self.DeclareVectorInputPort(
            "cable_velocity_command", m
        )
        self.cable_length_output = self.DeclareVectorOutputPort(
            "cable_length",
            m,
            self._calc_length,
            prerequisites_of_calc={self.xc_ticket()},
        )
        if self._has_velocity_state:
            self.cable_velocity_output = self.DeclareVectorOutputPort(
                "cable_velocity",
                m,
                self._calc_velocity_from_state,
                prerequisites_of_calc={self.xc_ticket()},
            )
        else:
            self.cable_velocity_output = self.DeclareVectorOutputPort(
                "cable_velocity",
                m,
                self._calc_velocity_from_input,
                prerequisites_of_calc={
                    self.input_port_ticket(
                        self.cable_velocity_command_input.get_index()
                    )
                },
            )

    @classmethod
    def from_robot(cls, robot: Robot, initial_lengths=None) -> "Winches":
        """Winches with the limits and time constant of robot.winch."""
        w = robot.winch
        return cls(
            robot.num_cables,
            w.max_velocity_m_per_s,
            w.max_acceleration_m_per_s2,
            w.time_constant_s,
            initial_lengths,
        )

    @property
    def num_cables(self) -> int:
        return self._m

    @property
    def time_constant(self) -> float:
        return self._T

    def set_lengths(self, context, lengths) -> None:
        """Sets the lengths l on context and puts the winches at rest (l̇ = 0)."""
        x = np.zeros(context.get_continuous_state_vector().size())
        x[: self._m] = _lengths(lengths, self._m, "lengths")
        context.SetContinuousState(x)

    def DoCalcTimeDerivatives(self, context, derivatives):
        core = self._core_winches
        if core is not None:
            # The same model in C, on views taken anew at each call (the
            # context's storage may move), into the preallocated _xdot.
            core(
                self.cable_velocity_command_input.EvalBasicVector(context).value(),
                context.get_continuous_state_vector().value()
                if self._has_velocity_state
                else None,
                self._xdot,
                self._v_max,
                self._a_max,
                self._T,
            )
            derivatives.SetFromVector(self._xdot)
            return
        # The reference, and the fallback. Scalar Python on lists, clamped
        # with comparisons: this runs at every derivative evaluation, and
        # np.clip (or min/max) on m numbers cost several times the rest.
        # A NaN command stays NaN.
        v_max, a_max, T = self._v_max, self._a_max, self._T
        command = self.cable_velocity_command_input.EvalBasicVector(context)
        u = [
            v_max if c > v_max else -v_max if c < -v_max else c
            for c in command.value().tolist()
        ]
        if not self._has_velocity_state:
            derivatives.SetFromVector(np.array(u))
            return
        ldot = context.get_continuous_state_vector().value()[self._m :].tolist()
        accel = [(ui - vi) / T for ui, vi in zip(u, ldot, strict=True)]
        accel = [a_max if a > a_max else -a_max if a < -a_max else a for a in accel]
        derivatives.SetFromVector(np.array(ldot + accel))

    def derivatives_batch(self, x, command) -> np.ndarray:
        """The state derivatives at rows of states x (N × 2m, or N × m with
        T = 0) and commands (N × m), the model of the class docstring on
        arrays: for a log's samples between integrator steps
        (assembly/dense_log.py), not for the simulation."""
        x = np.asarray(x, dtype=float)
        u = np.clip(np.asarray(command, dtype=float), -self._v_max, self._v_max)
        if not self._has_velocity_state:
            return u
        ldot = x[:, self._m :]
        accel = np.clip((u - ldot) / self._T, -self._a_max, self._a_max)
        return np.hstack([ldot, accel])

    def _calc_length(self, context, output):
        x = context.get_continuous_state_vector().value()
        output.SetFromVector(x[: self._m])

    def _calc_velocity_from_state(self, context, output):
        x = context.get_continuous_state_vector().value()
        output.SetFromVector(x[self._m :])

    def _calc_velocity_from_input(self, context, output):
        u = self.cable_velocity_command_input.Eval(context)
        output.SetFromVector(np.clip(u, -self._v_max, self._v_max))


def add_cable_length_feed(builder, winches: Winches):
    """The port of the winches' lengths l for the cable plant: their state
    through a C++ Demultiplexer, the same values as cable_length.

    Speed: the plant reads l at every derivative evaluation, where a Python
    output port (cable_length) costs far more than a C++ one; the state
    output port and the Demultiplexer are both C++."""
    m = winches.num_cables
    if winches.time_constant == 0:
        return winches.state_output  # the state is l itself
    split = builder.AddNamedSystem(
        f"{winches.get_name()}_cable_length", Demultiplexer([m, m])
    )
    builder.Connect(winches.state_output, split.get_input_port())
    return split.get_output_port(0)


def _lengths(value, m: int, field: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ConfigError(f"{field}: expected {m} numbers") from None
    if a.size != m:
        raise ConfigError(f"{field}: expected {m} numbers, got {a.size}")
    if not np.all(np.isfinite(a)) or np.any(a <= 0):
        raise ConfigError(f"{field}: expected positive finite lengths in m")
    return a
