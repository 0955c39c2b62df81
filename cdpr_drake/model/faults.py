"""The fault list of a scenario: kinds, fields and their validation."""

import dataclasses
import math

from cdpr_drake.common.errors import ConfigError, is_real

SENSOR_KINDS = ("sensor_dropout", "sensor_nan", "sensor_stuck")


CAMERA_KINDS = ("camera_frame_drop", "tag_occlusion")


WINCH_KINDS = ("winch_stall", "winch_saturation")


KINDS = ("cable_break", *SENSOR_KINDS, *CAMERA_KINDS, *WINCH_KINDS)


# The fields each kind uses, besides `kind`; the others must be left out.
_FIELDS = {
    "cable_break": {"cable", "t_start"},
    "sensor_dropout": {"cable", "t_start", "t_end"},
    "sensor_nan": {"cable", "t_start", "t_end"},
    "sensor_stuck": {"cable", "t_start", "t_end", "value"},
    "camera_frame_drop": {"rate", "seed", "t_start", "t_end"},
    "tag_occlusion": {"t_start", "t_end"},
    "winch_stall": {"cable", "t_start", "t_end"},
    "winch_saturation": {"cable", "t_start", "t_end", "max_velocity_m_per_s"},
}


_REQUIRED = {
    "sensor_stuck": {"value"},
    "camera_frame_drop": {"rate"},
    "winch_saturation": {"max_velocity_m_per_s"},
}


@dataclasses.dataclass
class FaultConfig:
    """One injected fault (see the module docstring for the kinds)."""

    kind: str = ""
    cable: int | None = None  # 1-based
    t_start: float = 0.0
    t_end: float | None = None  # None: until the end of the run
    value: float | None = None  # sensor_stuck: the reading, N
    rate: float | None = None  # camera_frame_drop: probability per frame
    seed: int | None = None  # camera_frame_drop: None uses the scenario seed
    max_velocity_m_per_s: float | None = None  # winch_saturation

    @property
    def end(self) -> float:
        return math.inf if self.t_end is None else self.t_end

    def active(self, t: float) -> bool:
        return self.t_start <= t < self.end


def validate_faults(faults, num_cables: int, where: str = "faults") -> None:
    """Refuses a bad faults list with one line naming the field."""
    if not isinstance(faults, list):
        raise ConfigError(f"{where}: expected a list of faults")
    for i, f in enumerate(faults):
        at = f"{where}[{i}]"
        if not isinstance(f, FaultConfig):
            raise ConfigError(f"{at}: expected a mapping with a kind")
        if f.kind not in KINDS:
            raise ConfigError(
                f"{at}.kind: expected one of {list(KINDS)}, got {f.kind!r}"
            )
        used = _FIELDS[f.kind]
        for field in ("cable", "t_end", "value", "rate", "seed"):
            if getattr(f, field) is not None and field not in used:
                raise ConfigError(f"{at}.{field}: not used by kind {f.kind!r}")
        if f.max_velocity_m_per_s is not None and "max_velocity_m_per_s" not in used:
            raise ConfigError(f"{at}.max_velocity_m_per_s: not used by kind {f.kind!r}")
        for field in sorted(_REQUIRED.get(f.kind, ())):
            if getattr(f, field) is None:
                raise ConfigError(f"{at}.{field}: required by kind {f.kind!r}")
        if "cable" in used:
            if f.cable is None:
                raise ConfigError(f"{at}.cable: required by kind {f.kind!r}")
            if (
                isinstance(f.cable, bool)
                or not isinstance(f.cable, int)
                or not 1 <= f.cable <= num_cables
            ):
                raise ConfigError(
                    f"{at}.cable: expected a cable number 1 to {num_cables}, "
                    f"got {f.cable!r}"
                )
        if not is_real(f.t_start) or not math.isfinite(f.t_start) or f.t_start < 0:
            raise ConfigError(f"{at}.t_start: expected a time ≥ 0 s, got {f.t_start!r}")
        if f.t_end is not None and (
            not is_real(f.t_end) or not math.isfinite(f.t_end) or f.t_end <= f.t_start
        ):
            raise ConfigError(
                f"{at}.t_end: expected a time after t_start ({f.t_start}), "
                f"got {f.t_end!r}"
            )
        if f.value is not None and (not is_real(f.value) or not math.isfinite(f.value)):
            raise ConfigError(f"{at}.value: expected a finite number, got {f.value!r}")
        if f.rate is not None and (not is_real(f.rate) or not 0.0 <= f.rate <= 1.0):
            raise ConfigError(
                f"{at}.rate: expected a probability 0 to 1, got {f.rate!r}"
            )
        if f.seed is not None and (
            isinstance(f.seed, bool) or not isinstance(f.seed, int) or f.seed < 0
        ):
            raise ConfigError(f"{at}.seed: expected an integer ≥ 0, got {f.seed!r}")
        v = f.max_velocity_m_per_s
        if v is not None and (not is_real(v) or not math.isfinite(v) or v < 0):
            raise ConfigError(
                f"{at}.max_velocity_m_per_s: expected a speed ≥ 0 m/s, got {v!r}"
            )
