"""The fault list of a scenario: kinds, fields and their validation."""

import dataclasses
import math

from cdpr_drake.common.errors import (
    ConfigError,
    finite_number,
    is_real,
    non_negative_number,
    one_of,
    whole_number,
)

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


# The fields that only some kinds use (None when not given).
_OPTIONAL = ("cable", "t_end", "value", "rate", "seed", "max_velocity_m_per_s")


_REQUIRED = {
    "sensor_stuck": {"value"},
    "camera_frame_drop": {"rate"},
    "winch_saturation": {"max_velocity_m_per_s"},
}


@dataclasses.dataclass
class FaultConfig:
    """One injected fault: `kind` and the fields it uses (_FIELDS above;
    what each kind does is said in cdpr_drake.systems.faults)."""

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

    def validate(self, where: str = "fault", num_cables: int | None = None) -> None:
        """Refuses a bad fault with one line naming the field: a known kind,
        only the fields it uses, the ones it needs, and their values. The
        cable number is checked against num_cables (None: any ≥ 1)."""
        kind = one_of(self.kind, KINDS, f"{where}.kind")
        used = _FIELDS[kind]
        for field in _OPTIONAL:
            if getattr(self, field) is not None and field not in used:
                raise ConfigError(f"{where}.{field}: not used by kind {kind!r}")
        for field in sorted(_REQUIRED.get(kind, ())):
            if getattr(self, field) is None:
                raise ConfigError(f"{where}.{field}: required by kind {kind!r}")
        if "cable" in used:
            if self.cable is None:
                raise ConfigError(f"{where}.cable: required by kind {kind!r}")
            high = "" if num_cables is None else f" to {num_cables}"
            if (
                isinstance(self.cable, bool)
                or not isinstance(self.cable, int)
                or self.cable < 1
                or (num_cables is not None and self.cable > num_cables)
            ):
                raise ConfigError(
                    f"{where}.cable: expected a cable number 1{high}, "
                    f"got {self.cable!r}"
                )
        non_negative_number(self.t_start, f"{where}.t_start", "a time", "s")
        if self.t_end is not None and (
            not is_real(self.t_end)
            or not math.isfinite(self.t_end)
            or self.t_end <= self.t_start
        ):
            raise ConfigError(
                f"{where}.t_end: expected a time after t_start ({self.t_start}), "
                f"got {self.t_end!r}"
            )
        if self.value is not None:
            finite_number(self.value, f"{where}.value")
        if self.rate is not None and (
            not is_real(self.rate) or not 0.0 <= self.rate <= 1.0
        ):
            raise ConfigError(
                f"{where}.rate: expected a probability 0 to 1, got {self.rate!r}"
            )
        if self.seed is not None:
            whole_number(self.seed, f"{where}.seed", minimum=0)
        if self.max_velocity_m_per_s is not None:
            non_negative_number(
                self.max_velocity_m_per_s,
                f"{where}.max_velocity_m_per_s",
                "a speed",
                "m/s",
            )


def validate_faults(faults, num_cables: int | None, where: str = "faults") -> None:
    """Refuses a bad faults list with one line naming the field."""
    if not isinstance(faults, list | tuple):
        raise ConfigError(f"{where}: expected a list of faults")
    for i, f in enumerate(faults):
        if not isinstance(f, FaultConfig):
            raise ConfigError(f"{where}[{i}]: expected a mapping with a kind")
        f.validate(f"{where}[{i}]", num_cables)
