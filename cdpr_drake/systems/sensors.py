"""The tension sensors: true cable tensions in, measured tensions out.

Paper Fig. 4, block "TensionSensors"; the sensors are near the anchors B_i,
with the range, accuracy and repeatability of docs/notes.md, section 4. A
robot may put them at the winch instead (robot.tension_sensor.location):
the two ends differ on a heavy cable by its weight, and the sensors then
read CablePlant's tension_sensed (its tension at B_i or at the winch, as the
robot says) rather than its tension at B_i.
"""

import numpy as np
from pydrake.systems.framework import BasicVector

from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    non_negative_number,
    one_of,
    positive_number,
    whole_number,
)
from cdpr_drake.model.robot import SENSOR_LOCATIONS, Robot
from cdpr_drake.systems.leaf_system import DiscreteLeafSystem
from cdpr_drake.systems.noise import NoiseBlocks
from cdpr_drake.systems.plant import core_function

# spawn_key prefixes of the two random streams derived from the seed.
_BIAS_STREAM = 0


_NOISE_STREAM = 1


class TensionSensors(DiscreteLeafSystem):
    """m tension sensors, sampled periodically and held. Discrete.

    Input port:
      tension_true (m): the true cable tensions τ where the sensors are
        (`location`: "anchor", near B_i, or "winch"), N.
    Output port:
      tension_measured (m): τ_m = clip(τ + b + n_k, min_N, max_N), N.

    Rate: one sample at initialization (so the output is a measurement from
    t = 0 on, not zeros) and then every `period` s, at t = period, 2 period, …
    (offset = period). Use the TCA period. The output is the discrete state,
    so it has no direct feedthrough and is held between samples.

    Noise: the bias b_i ~ N(0, accuracy_N²) is drawn once per sensor when the
    system is made (a calibration error, the same in every context); the noise
    n_k ~ N(0, repeatability_N²) is fresh at every sample. ideal=True makes b
    and n zero; the range clip stays, because it is the sensor's, not noise.

    Determinism: both are drawn with numpy.random.default_rng from
    SeedSequence(seed, spawn_key=...): the bias from stream (0,), the noise of
    sample k from stream (1, k), where k counts the samples and is kept in a
    second discrete state group. So a sample depends only on (seed, k): not on
    how many contexts were made, and cloning or restoring a context replays
    the same noise. The draws are made a few samples ahead
    (systems/noise.py), which changes when they are made, not what.

    Parameters (defaults in TensionSensorConfig, model/robot.py): min_N −25, max_N
    75, accuracy_N 0.24, repeatability_N 0.01, all in N.
    """

    def __init__(
        self,
        num_cables: int,
        period: float,
        min_N: float,
        max_N: float,
        accuracy_N: float,
        repeatability_N: float,
        seed: int = 0,
        ideal: bool = False,
        location: str = "anchor",
    ):
        super().__init__()
        # The checks of sensors made without a robot (robot.tension_sensor
        # has its own).
        self.location = one_of(location, SENSOR_LOCATIONS, "location")
        m = whole_number(num_cables, "num_cables", minimum=1)
        period = positive_number(period, "period")
        min_N = finite_number(min_N, "min_N")
        max_N = finite_number(max_N, "max_N")
        if min_N >= max_N:
            raise ConfigError(f"max_N: expected more than min_N ({min_N}), got {max_N}")
        accuracy_N = non_negative_number(accuracy_N, "accuracy_N")
        repeatability_N = non_negative_number(repeatability_N, "repeatability_N")
        seed = whole_number(seed, "seed", minimum=0)
        if not isinstance(ideal, bool | np.bool_):
            raise ConfigError(f"ideal: expected true or false, got {ideal!r}")

        self._m = m
        self._period = period
        self._min_N = min_N
        self._max_N = max_N
        self._seed = int(seed)
        self._ideal = bool(ideal)
        self._repeatability_N = 0.0 if ideal else repeatability_N
        self._noise = NoiseBlocks(self._draw_noise)
        self._core_sample = core_function("sensor_sample")
        self._tau = np.empty(m)
        if ideal:
            self._bias = np.zeros(m)
        else:
            rng = np.random.default_rng(
                np.random.SeedSequence(self._seed, spawn_key=(_BIAS_STREAM,))
            )
            self._bias = rng.normal(0.0, accuracy_N, m)

        self.tension_true_input = self.DeclareVectorInputPort("tension_true", m)
        self._measured_index = self.DeclareDiscreteState(m)
        # Float is exact for sample counts below 2**53.
        self._count_index = self.DeclareDiscreteState(BasicVector([0.0]))
        self.DeclareInitializationDiscreteUpdateEvent(self._sample)
        self.DeclarePeriodicDiscreteUpdateEvent(period, period, self._sample)
        self.tension_measured_output = self.DeclareStateOutputPort(
            "tension_measured", self._measured_index
        )

    @classmethod
    def from_robot(
        cls, robot: Robot, period: float, seed: int = 0, ideal: bool = False
    ) -> "TensionSensors":
        """Sensors with the range and noise of robot.tension_sensor."""
        s = robot.tension_sensor
        return cls(
            robot.num_cables,
            period,
            s.min_N,
            s.max_N,
            s.accuracy_N,
            s.repeatability_N,
            seed=seed,
            ideal=ideal,
            location=s.location,
        )

    @property
    def num_cables(self) -> int:
        return self._m

    @property
    def period(self) -> float:
        return self._period

    @property
    def bias(self) -> np.ndarray:
        """The per-sensor bias b, N (a copy)."""
        return self._bias.copy()

    def noise(self, k: int) -> np.ndarray:
        """n_k (m), the noise of sample k: a pure function of (seed, k)."""
        return self._noise(k)

    def _draw_noise(self, k: int) -> np.ndarray:
        rng = np.random.default_rng(
            np.random.SeedSequence(self._seed, spawn_key=(_NOISE_STREAM, k))
        )
        return rng.normal(0.0, self._repeatability_N, self._m)

    def _sample(self, context, discrete_state):
        k = int(context.get_discrete_state(self._count_index).GetAtIndex(0))
        noise = self.noise(k) if self._repeatability_N > 0 else None
        if self._core_sample is not None:  # the same arithmetic in one call
            tau = self._tau
            self._core_sample(
                self.tension_true_input.EvalBasicVector(context).value(),
                self._bias,
                noise,
                self._min_N,
                self._max_N,
                tau,
            )
        else:
            tau = self.tension_true_input.Eval(context) + self._bias
            if noise is not None:
                tau += noise
            # np.clip's Python wrapper costs more than the two ufuncs it runs;
            # these give the same values (NaN passes through both).
            np.maximum(tau, self._min_N, out=tau)
            np.minimum(tau, self._max_N, out=tau)
        discrete_state.set_value(self._measured_index, tau)
        # SetAtIndex: set_value from a list costs much more.
        discrete_state.get_mutable_vector(self._count_index).SetAtIndex(0, k + 1.0)
