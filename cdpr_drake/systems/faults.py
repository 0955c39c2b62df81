"""Injected faults: the scenario's `faults:` list and the small systems that
make_diagram inserts between the blocks of Fig. 4 to apply them, so that the
blocks themselves stay fault-free.

Schema (one YAML mapping per fault, `kind` plus the fields it uses; times in
s of simulated time, cables 1-based, `t_end` left out means "to the end"):

  cable_break        {cable, t_start}                  the cable snaps at t_start:
                                                       tension 0 from then on
  sensor_dropout     {cable, t_start, t_end}           no new readings: the
                                                       reading holds the last
                                                       one before t_start
  sensor_nan         {cable, t_start, t_end}           the sensor reads NaN
  sensor_stuck       {cable, value, t_start, t_end}    the sensor reads `value` N
  camera_frame_drop  {rate, seed, t_start, t_end}      each frame is lost with
                                                       probability `rate`
                                                       (seed: the scenario's if
                                                       left out)
  tag_occlusion      {t_start, t_end}                  the tag is hidden
  winch_stall        {cable, t_start, t_end}           the winch does not turn
                                                       (commanded velocity 0)
  winch_saturation   {cable, max_velocity_m_per_s,     the winch cannot turn
                      t_start, t_end}                  faster than this

Where they go (make_diagram):

  Winches → CableBreak → CablePlant          cable_break
  TensionSensors → SensorFaults → TCA        sensor_*  (the logs and the
                                             stability monitor see the faulty
                                             readings too: they are what the
                                             controller saw, NaN included)
  Camera → CameraFaults → FeatureExtraction  camera_frame_drop, tag_occlusion
  VS+TCA → WinchFaults → Winches             winch_*

A fault system is inserted only when the scenario has a fault of its kind, so
a scenario without faults builds exactly the diagram it always did.

Timing. CableBreak, SensorFaults and WinchFaults switch their faults on and
off by discrete events at exactly t_start and t_end (their outputs depend on
that state, not on the clock), so the integrator steps to the switch rather
than across it, and every system that samples at that same instant sees the
fault switch consistently (after the instant, never half-way). CameraFaults
is a pure function of the frame index k = ⌊t / period⌋ of the frame being
read: frame k is lost when t_start ≤ k·period < t_end and, for frame drops,
when a uniform draw from numpy's generator seeded by (seed, k) is below rate,
so a run is reproducible and a frame's fate does not depend on who reads it.
"""

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.sensors import ImageRgba8U

from cdpr_drake.common.errors import ConfigError, positive_number, whole_number
from cdpr_drake.model.faults import (
    CAMERA_KINDS,
    SENSOR_KINDS,
    WINCH_KINDS,
    validate_faults,
)
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem

# A one-shot timed event is a periodic one whose period outlasts any run.
_ONCE_PERIOD_S = 1e9


class _SwitchedFaults(DiscreteLeafSystem):
    """Base of the fault systems that switch by events: a discrete state
    `active` (one flag per fault), set at initialisation and by one-shot
    events at every t_start and t_end."""

    def __init__(self, faults):
        super().__init__()
        self._faults = list(faults)
        n = max(len(self._faults), 1)
        self._active_index = self.DeclareDiscreteState(np.zeros(n))
        self.DeclareInitializationDiscreteUpdateEvent(self._switch)
        times = sorted(
            {f.t_start for f in self._faults}
            | {f.t_end for f in self._faults if f.t_end is not None}
        )
        for t in times:
            self.DeclarePeriodicDiscreteUpdateEvent(_ONCE_PERIOD_S, t, self._switch)

    @property
    def faults(self) -> list:
        return list(self._faults)

    def active(self, context) -> np.ndarray:
        """The flags of the faults active now (bool, one per fault)."""
        flags = context.get_discrete_state(self._active_index).value()
        return flags[: len(self._faults)] > 0.5

    def _switch(self, context, discrete_state):
        t = context.get_time()
        was = self.active(context)
        now = np.array([f.active(t) for f in self._faults], dtype=bool)
        self._on_switch(context, discrete_state, was, now)
        flags = np.zeros(max(len(self._faults), 1))
        flags[: len(self._faults)] = now
        discrete_state.set_value(self._active_index, flags)

    def _on_switch(self, context, discrete_state, was, now):
        pass


class CableBreak(_SwitchedFaults):
    """Broken cables: their unstretched length becomes infinite, so the cable
    law (d ≤ l) gives them no tension. Discrete switch, direct feedthrough.

    Input port:
      cable_length (m): unstretched lengths l from the winches, m.
    Output port:
      cable_length (m): l, with +inf for every cable broken by now.

    The winches go on reeling the broken cable (their logged length stays
    finite); only the plant sees it gone.
    """

    def __init__(self, num_cables: int, faults):
        num_cables = whole_number(num_cables, "num_cables", minimum=1)
        validate_faults(list(faults), num_cables)
        faults = [f for f in faults if f.kind == "cable_break"]
        super().__init__(faults)
        self._m = num_cables
        self.cable_length_input = self.DeclareVectorInputPort(
            "cable_length", num_cables
        )
        self.cable_length_output = self.DeclareVectorOutputPort(
            "cable_length",
            num_cables,
            self._calc,
            prerequisites_of_calc={
                self.input_port_ticket(self.cable_length_input.get_index()),
                self.discrete_state_ticket(self._active_index),
            },
        )

    def _calc(self, context, output):
        l = self.cable_length_input.Eval(context).copy()
        for f, on in zip(self._faults, self.active(context), strict=True):
            if on:
                l[f.cable - 1] = math.inf
        output.SetFromVector(l)


class SensorFaults(_SwitchedFaults):
    """Faulty tension sensors. Discrete switch, direct feedthrough.

    Input port:
      tension_measured (m): readings from TensionSensors, N.
    Output port:
      tension_measured (m): the readings the controller gets: NaN
        (sensor_nan), `value` (sensor_stuck) or the last reading before
        t_start (sensor_dropout) for the faulty cables while their fault is
        active; the input otherwise. When two faults of one cable overlap,
        the later one in the list wins.

    TCA ignores a non-finite reading (eq. 11 is applied to finite ones only),
    so a NaN sensor leaves its cable uncorrected; a stuck or dropped-out one
    is not detectable from its reading and TCA acts on it as it reads.
    """

    def __init__(self, num_cables: int, faults):
        num_cables = whole_number(num_cables, "num_cables", minimum=1)
        validate_faults(list(faults), num_cables)
        faults = [f for f in faults if f.kind in SENSOR_KINDS]
        super().__init__(faults)
        self._held_index = self.DeclareDiscreteState(np.zeros(max(len(faults), 1)))
        self.tension_measured_input = self.DeclareVectorInputPort(
            "tension_measured", num_cables
        )
        self.tension_measured_output = self.DeclareVectorOutputPort(
            "tension_measured",
            num_cables,
            self._calc,
            prerequisites_of_calc={
                self.input_port_ticket(self.tension_measured_input.get_index()),
                self.all_state_ticket(),
            },
        )

    def _on_switch(self, context, discrete_state, was, now):
        if not np.any(now & ~was):
            return
        tau = self.tension_measured_input.Eval(context)
        held = context.get_discrete_state(self._held_index).value().copy()
        for j, f in enumerate(self._faults):
            if now[j] and not was[j]:
                held[j] = tau[f.cable - 1]
        discrete_state.set_value(self._held_index, held)

    def _calc(self, context, output):
        tau = self.tension_measured_input.Eval(context).copy()
        held = context.get_discrete_state(self._held_index).value()
        for j, (f, on) in enumerate(
            zip(self._faults, self.active(context), strict=True)
        ):
            if not on:
                continue
            if f.kind == "sensor_nan":
                tau[f.cable - 1] = math.nan
            elif f.kind == "sensor_stuck":
                tau[f.cable - 1] = f.value
            else:  # sensor_dropout
                tau[f.cable - 1] = held[j]
        output.SetFromVector(tau)


class WinchFaults(_SwitchedFaults):
    """Faulty winches, on the command path. Discrete switch, direct
    feedthrough.

    Input port:
      cable_velocity_command (m): l̇ + δl̇ from VS+TCA, m/s.
    Output port:
      cable_velocity_command (m): 0 for a stalled winch, clipped to
        ±max_velocity_m_per_s for a saturated one, while the fault is active.

    A stalled winch is modelled as a zero command: with the winch velocity
    loop (robot.winch.time_constant_s) it stops within its acceleration
    limit rather than instantly.
    """

    def __init__(self, num_cables: int, faults):
        num_cables = whole_number(num_cables, "num_cables", minimum=1)
        validate_faults(list(faults), num_cables)
        faults = [f for f in faults if f.kind in WINCH_KINDS]
        super().__init__(faults)
        self.cable_velocity_command_input = self.DeclareVectorInputPort(
            "cable_velocity_command", num_cables
        )
        self.cable_velocity_command_output = self.DeclareVectorOutputPort(
            "cable_velocity_command",
            num_cables,
            self._calc,
            prerequisites_of_calc={
                self.input_port_ticket(self.cable_velocity_command_input.get_index()),
                self.discrete_state_ticket(self._active_index),
            },
        )

    def _calc(self, context, output):
        u = self.cable_velocity_command_input.Eval(context).copy()
        for f, on in zip(self._faults, self.active(context), strict=True):
            if not on:
                continue
            i = f.cable - 1
            if f.kind == "winch_stall":
                u[i] = 0.0
            else:
                v = f.max_velocity_m_per_s
                u[i] = min(max(u[i], -v), v)
        output.SetFromVector(u)


class CameraFaults(DiscreteLeafSystem):
    """Lost camera frames, between the camera and FeatureExtraction. No state;
    direct feedthrough.

    Input and output ports, by `source`:
      "corners": corners_px (8) and visible (1) from GeometricCamera; the
        corners pass through, visible is 0 on a lost frame.
      "image": rgb_image (abstract ImageRgba8U); a lost frame is a black
        image, in which FeatureExtraction finds no tag.

    Frame k (exposed at k · period) is lost when a tag_occlusion has
    t_start ≤ k · period < t_end, or a camera_frame_drop is active then and
    numpy's default_rng([seed, k]).random() < rate (module docstring).
    """

    def __init__(self, period: float, faults, seed: int, source="corners", size=None):
        super().__init__()
        validate_faults(list(faults), None)
        self._faults = [f for f in faults if f.kind in CAMERA_KINDS]
        self._period = positive_number(period, "period")
        self._seed = whole_number(seed, "seed", minimum=0)
        self.source = source
        if source == "corners":
            self.corners_input = self.DeclareVectorInputPort("corners_px", 8)
            self.visible_input = self.DeclareVectorInputPort("visible", 1)
            self.corners_output = self.DeclareVectorOutputPort(
                "corners_px", 8, self._calc_corners
            )
            self.visible_output = self.DeclareVectorOutputPort(
                "visible", 1, self._calc_visible
            )
        elif source == "image":
            width, height = size
            model = AbstractValue.Make(ImageRgba8U(width, height))
            self._black = ImageRgba8U(width, height)
            self.rgb_image_input = self.DeclareAbstractInputPort("rgb_image", model)
            self.rgb_image_output = self.DeclareAbstractOutputPort(
                "rgb_image", lambda: model.Clone(), self._calc_image
            )
        else:
            raise ConfigError(
                f"CameraFaults source: expected 'corners' or 'image', got {source!r}"
            )

    def frame_index(self, t: float) -> int:
        # The frame read at t was exposed at ⌊t / period⌋ · period; the small
        # slack absorbs the rounding of t = k · period + offset.
        return int(math.floor(t / self._period + 1e-9))

    def frame_lost(self, k: int) -> bool:
        t_k = k * self._period
        for f in self._faults:
            if not f.active(t_k):
                continue
            if f.kind == "tag_occlusion":
                return True
            seed = self._seed if f.seed is None else f.seed
            if np.random.default_rng([seed, k]).random() < f.rate:
                return True
        return False

    def _lost_now(self, context) -> bool:
        return self.frame_lost(self.frame_index(context.get_time()))

    def _calc_corners(self, context, output):
        output.SetFromVector(self.corners_input.Eval(context))

    def _calc_visible(self, context, output):
        visible = self.visible_input.Eval(context)[0]
        output.SetAtIndex(0, 0.0 if self._lost_now(context) else visible)

    def _calc_image(self, context, output):
        if self._lost_now(context):
            output.set_value(self._black)
        else:
            output.set_value(self.rgb_image_input.Eval(context))
