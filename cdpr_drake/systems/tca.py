"""The tension correction algorithm (TCA) of paper Sec. III, eq. 11."""

import numpy as np

from cdpr_drake.common.errors import (
    finite_number,
    non_negative_number,
    positive_number,
    whole_number,
)
from cdpr_drake.model.tca import tension_correction
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.plant import core_function


class TensionCorrection(DiscreteLeafSystem):
    """Cable velocity correction from measured tensions, eq. 11. Discrete, its
    own period `period` (the TCA loop: 25 Hz in the paper's experiments, up
    to 512 Hz).

    Input port:
      tension_measured (m): measured cable tensions τ_m, N.
    Output port:
      cable_velocity_correction (m): δl̇ ≤ 0, m/s, held between updates.

    Parameters: tau_threshold τ_t (N, the tension under which a cable counts
    as slack; the paper uses 1 N), k_c (m/(N·s), ≥ 0; the paper uses 0.04)
    and enabled (False: the output is always zero and no event is declared,
    which is the "VS without TCA" experiments).

    The correction is computed from the tensions at each update and held in
    discrete state (starting at zero), so the output has no direct
    feedthrough from the sensors. With the compiled core, eq. 11 is its
    `tca`, the same bits as model.tca.tension_correction.
    """

    def __init__(
        self,
        period: float,
        num_cables: int,
        tau_threshold: float,
        k_c: float,
        enabled: bool = True,
        offset: float = 0.0,
    ):
        super().__init__()
        period = positive_number(period, "period")
        m = whole_number(num_cables, "num_cables", minimum=1)
        self._tau_t = finite_number(tau_threshold, "tau_threshold")
        self._k_c = non_negative_number(k_c, "k_c")
        offset = non_negative_number(offset, "offset")
        self._period = period
        self._enabled = bool(enabled)

        self._core_tca = core_function("tca")
        self._delta_l_dot = np.empty(m)
        self.tension_measured_input = self.DeclareVectorInputPort("tension_measured", m)
        self._correction_index = self.DeclareDiscreteState(m)
        if self._enabled:
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=period, offset_sec=offset, update=self._update
            )
        self.cable_velocity_correction_output = self.DeclareStateOutputPort(
            "cable_velocity_correction", self._correction_index
        )

    @property
    def period(self) -> float:
        return self._period

    @property
    def enabled(self) -> bool:
        return self._enabled

    def _update(self, context, discrete_state):
        tau_m = self.tension_measured_input.EvalBasicVector(context).value()
        if self._core_tca is None:
            delta_l_dot = tension_correction(tau_m, self._tau_t, self._k_c)
        else:  # the same formula, the same bits, in one call
            delta_l_dot = self._delta_l_dot
            self._core_tca(tau_m, self._tau_t, self._k_c, delta_l_dot)
        discrete_state.get_mutable_vector(self._correction_index).set_value(delta_l_dot)
