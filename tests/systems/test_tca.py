"""Tests of cdpr_drake.systems.tca: the tension correction of eq. 11."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from cdpr_drake.common.errors import ConfigError
from cdpr_drake.model.tca import tension_correction
from cdpr_drake.systems.tca import TensionCorrection

TAU_T = 1.0  # N
K_C = 0.04  # m/(N s)
# τ_m and the δl̇ of eq. 11 by hand: −0.04 (1 − τ) below 1 N, else 0; a
# non-finite reading is ignored.
TAU_M = [0.0, 0.5, 1.0, 2.0, -3.0, np.nan, np.inf, -np.inf]
DELTA_L_DOT = [-0.04, -0.02, 0.0, 0.0, -0.16, 0.0, 0.0, 0.0]


def _update_and_read(tca, context):
    context.SetDiscreteState(tca.EvalUniquePeriodicDiscreteUpdate(context))
    return tca.cable_velocity_correction_output.Eval(context)


def test_eq11_by_hand():
    np.testing.assert_allclose(
        tension_correction(TAU_M, TAU_T, K_C), DELTA_L_DOT, atol=1e-15
    )
    tca = TensionCorrection(1 / 512, len(TAU_M), TAU_T, K_C)
    context = tca.CreateDefaultContext()
    tca.tension_measured_input.FixValue(context, TAU_M)
    out = _update_and_read(tca, context)
    np.testing.assert_allclose(out, DELTA_L_DOT, atol=1e-15)
    assert np.all(out <= 0.0)  # TCA only ever shortens (Sec. III)


def test_zero_gain_gives_zero():
    tca = TensionCorrection(0.04, 8, TAU_T, 0.0)
    context = tca.CreateDefaultContext()
    tca.tension_measured_input.FixValue(context, TAU_M)
    np.testing.assert_array_equal(_update_and_read(tca, context), np.zeros(8))


def test_output_is_held_at_its_own_rate():
    period = 1 / 512
    tca = TensionCorrection(period, 8, TAU_T, K_C)
    assert not tca.HasAnyDirectFeedthrough()
    assert tca.GetUniquePeriodicDiscreteUpdateAttribute().period_sec() == period

    simulator = Simulator(tca)
    context = simulator.get_mutable_context()
    tca.tension_measured_input.FixValue(context, TAU_M)
    out = tca.cable_velocity_correction_output
    np.testing.assert_array_equal(out.Eval(context), np.zeros(8))  # initial
    simulator.AdvanceTo(0.5 * period)  # the update at t = 0 has run
    np.testing.assert_allclose(out.Eval(context), DELTA_L_DOT, atol=1e-15)
    # A new reading reaches the output only at the next tick.
    tca.tension_measured_input.FixValue(context, np.full(8, 5.0))
    simulator.AdvanceTo(0.9 * period)
    np.testing.assert_allclose(out.Eval(context), DELTA_L_DOT, atol=1e-15)
    simulator.AdvanceTo(1.1 * period)
    np.testing.assert_array_equal(out.Eval(context), np.zeros(8))


def test_disabled_is_always_zero():
    tca = TensionCorrection(0.04, 8, TAU_T, K_C, enabled=False)
    assert not tca.enabled
    simulator = Simulator(tca)
    context = simulator.get_mutable_context()
    tca.tension_measured_input.FixValue(context, TAU_M)
    simulator.AdvanceTo(0.2)
    np.testing.assert_array_equal(
        tca.cable_velocity_correction_output.Eval(context), np.zeros(8)
    )


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(period=0.0), "period"),
        (dict(period=np.inf), "period"),
        (dict(num_cables=0), "num_cables"),
        (dict(num_cables=8.0), "num_cables"),
        (dict(tau_threshold=np.nan), "tau_threshold"),
        (dict(tau_threshold=np.inf), "tau_threshold"),
        (dict(k_c=-0.04), "k_c"),
        (dict(k_c=np.nan), "k_c"),
    ],
)
def test_config_errors(kwargs, field):
    args = dict(period=0.04, num_cables=8, tau_threshold=TAU_T, k_c=K_C) | kwargs
    with pytest.raises(ConfigError, match=f"^{field}:"):
        TensionCorrection(**args)
