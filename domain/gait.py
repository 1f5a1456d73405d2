"""The gait: one commanded gait, its id, and its conversions to SET_GAIT, JSON and the gait array's rows.

A gait is (frequency_hz, stroke_amplitude_deg, pitch_amplitude_deg, stroke_pitch_offset_deg, direction), all
commanded values; direction is the protocol's enum (FORWARD 0, BACKWARD 1). JSON (journal, recording metadata,
/fin/gait) spells the direction "forward" / "backward"; arrays and tables hold 0 / 1 (docs/architecture.md).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from domain.attainable import attainable, limits
from protocol.messages import Direction, SetGait

#: the gait array's columns, in this order (model inputs, search candidates, the grid): direction 0 / 1
GAIT_COLUMNS = ("frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg", "direction")
#: the direction's JSON spelling
DIRECTION_NAMES = {Direction.FORWARD: "forward", Direction.BACKWARD: "backward"}
DIRECTIONS = tuple(DIRECTION_NAMES.values())
FORWARD, BACKWARD = int(Direction.FORWARD), int(Direction.BACKWARD)


def as_direction(value: Any) -> Direction:
    """A direction from any of its spellings: Direction, 0/1 (also 0.0/1.0), 'forward'/'backward', 'fwd'/'bwd'."""
    if isinstance(value, str):
        key = value.strip().lower()
        for d, name in DIRECTION_NAMES.items():
            if key in (name, _short(d)):
                return d
        raise ValueError(f"direction {value!r} is not one of {', '.join(DIRECTIONS)}")
    number = int(round(float(value)))
    try:
        return Direction(number)
    except ValueError:
        raise ValueError(f"direction {value!r} is not 0 (forward) or 1 (backward)") from None


def _short(d: Direction) -> str:
    return "fwd" if d == Direction.FORWARD else "bwd"


@dataclass(frozen=True)
class Gait:
    """One commanded gait (docs/architecture.md, "Gait identity")."""

    frequency_hz: float
    stroke_amplitude_deg: float
    pitch_amplitude_deg: float
    stroke_pitch_offset_deg: float
    direction: Direction = Direction.FORWARD

    def __post_init__(self) -> None:
        object.__setattr__(self, "direction", as_direction(self.direction))

    @property
    def direction_name(self) -> str:
        """'forward' or 'backward'."""
        return DIRECTION_NAMES[self.direction]

    @property
    def attainable(self) -> bool:
        """Whether the commanded amplitudes lie inside Eq. 1."""
        return bool(attainable(self.frequency_hz, self.stroke_amplitude_deg, self.pitch_amplitude_deg))

    def label(self) -> str:
        """`f{f:.3f}_s{stroke:g}_p{pitch:g}_o{offset:g}_{fwd|bwd}`: the gait id without its index."""
        return (f"f{self.frequency_hz:.3f}_s{self.stroke_amplitude_deg:g}_p{self.pitch_amplitude_deg:g}"
                f"_o{self.stroke_pitch_offset_deg:g}_{_short(self.direction)}")

    def gait_id(self, index: int) -> str:
        """`g{index:04d}_` + label(): the file and dataset key of the gait at a position of the planned order."""
        return f"g{index:04d}_{self.label()}"

    def clipped(self, margin_deg: float) -> Gait:
        """The gait with each amplitude cut to `margin_deg` inside its Eq. 1 bound (never below 0), to 3 decimals."""
        s_max, p_max = (float(x) for x in limits(self.frequency_hz))
        stroke = min(self.stroke_amplitude_deg, max(0.0, s_max - margin_deg))
        pitch = min(self.pitch_amplitude_deg, max(0.0, p_max - margin_deg))
        return Gait(self.frequency_hz, round(stroke, 3), round(pitch, 3), self.stroke_pitch_offset_deg, self.direction)

    def set_gait(self, cycles: int) -> SetGait:
        """The SET_GAIT message that commands this gait for `cycles` cycles."""
        return SetGait(frequency_hz=float(self.frequency_hz), stroke_amplitude_deg=float(self.stroke_amplitude_deg),
                       pitch_amplitude_deg=float(self.pitch_amplitude_deg),
                       stroke_pitch_offset_deg=float(self.stroke_pitch_offset_deg), cycles=int(cycles),
                       direction=self.direction)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: the five fields, direction spelled 'forward' / 'backward'."""
        return {"frequency_hz": self.frequency_hz, "stroke_amplitude_deg": self.stroke_amplitude_deg,
                "pitch_amplitude_deg": self.pitch_amplitude_deg,
                "stroke_pitch_offset_deg": self.stroke_pitch_offset_deg, "direction": self.direction_name}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Gait:
        """From its JSON form, a /fin/gait message's fields or a table row (direction in any spelling; default
        forward)."""
        return cls(float(d["frequency_hz"]), float(d["stroke_amplitude_deg"]), float(d["pitch_amplitude_deg"]),
                   float(d["stroke_pitch_offset_deg"]), as_direction(d.get("direction", Direction.FORWARD)))

    def to_row(self) -> np.ndarray:
        """The gait array's row (5,) float64 in GAIT_COLUMNS order."""
        return np.array([self.frequency_hz, self.stroke_amplitude_deg, self.pitch_amplitude_deg,
                         self.stroke_pitch_offset_deg, float(self.direction)])

    def to_tuple(self) -> tuple[float, float, float, float, int]:
        """(f, stroke, pitch, offset, direction 0/1): the row as plain Python numbers."""
        return (float(self.frequency_hz), float(self.stroke_amplitude_deg), float(self.pitch_amplitude_deg),
                float(self.stroke_pitch_offset_deg), int(self.direction))

    @classmethod
    def from_row(cls, row: Any) -> Gait:
        """From a gait array row (f, stroke, pitch, offset, direction 0/1)."""
        g = np.asarray(row, float)
        return cls(float(g[0]), float(g[1]), float(g[2]), float(g[3]), as_direction(g[4]))

    @classmethod
    def from_set_gait(cls, msg: SetGait) -> Gait:
        """The gait a SET_GAIT message commands."""
        return cls(float(msg.frequency_hz), float(msg.stroke_amplitude_deg), float(msg.pitch_amplitude_deg),
                   float(msg.stroke_pitch_offset_deg), as_direction(msg.direction))
