"""The sensor calibration as data: per-channel gain and zero, the nominal default, and its JSON form (files and
every recording's metadata). The procedure that measures one lives in bench.calibration."""

from __future__ import annotations

import datetime as dt
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from domain.channels import CHANNELS

FORMAT_VERSION = 1


class CalibrationError(ValueError):
    """A calibration is missing, malformed, too old or lacks a channel; the message names the file and the fix."""


@dataclass(frozen=True)
class ChannelCal:
    """value = (counts - offset) * gain (offset in counts); residual_rms in the channel's unit (0 for nominal)."""

    unit: str
    offset: float
    gain: float
    residual_rms: float = 0.0
    points: int = 0

    def to_units(self, counts: Any) -> Any:
        """Counts to the channel's unit."""
        return (np.asarray(counts, dtype=np.float64) - self.offset) * self.gain


@dataclass(frozen=True)
class Calibration:
    """A full sensor calibration, where it came from and when it was made."""

    channels: dict[str, ChannelCal]
    source: str = "nominal"  #: "nominal" or the calibration file's path
    created: str = ""  #: ISO 8601 UTC; "" for nominal
    device_id: str = ""
    notes: dict[str, Any] = field(default_factory=dict)

    @property
    def is_nominal(self) -> bool:
        """Whether this is the nominal scaling (no calibration file)."""
        return self.source == "nominal"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (files and recording metadata)."""
        return {"format_version": FORMAT_VERSION, "source": self.source, "created": self.created,
                "device_id": self.device_id, "notes": self.notes,
                "channels": {k: asdict(v) for k, v in self.channels.items()}}

    @classmethod
    def from_dict(cls, doc: dict[str, Any]) -> Calibration:
        """From the JSON form (a recording's `calibration` metadata); no channels: the nominal scaling."""
        if "channels" not in doc:
            return nominal()
        units = {c.field: c.unit for c in CHANNELS}  # a channel written without its unit (older writers) gets it here
        try:
            channels = {k: ChannelCal(**{"unit": units.get(k, ""), **v}) for k, v in doc["channels"].items()}
        except (TypeError, AttributeError) as exc:
            raise CalibrationError(f"calibration of the wrong shape ({exc}); each channel needs gain and offset"
                                   ) from None
        return cls(channels, doc.get("source", "nominal"), doc.get("created", ""), doc.get("device_id", ""),
                   doc.get("notes", {}))

    def age_days(self, now: dt.datetime) -> float:
        """Days since it was made (nominal: infinitely old is wrong, so 0: it never goes stale)."""
        if self.is_nominal or not self.created:
            return 0.0
        return (now - dt.datetime.fromisoformat(self.created)).total_seconds() / 86400


def nominal() -> Calibration:
    """The nominal ADC scaling (domain/channels.toml), used when a campaign names no calibration file."""
    return Calibration({c.field: ChannelCal(c.unit, c.zero_counts, c.per_count) for c in CHANNELS})


def channel_constants(calibration: dict[str, Any], name: str) -> tuple[float, float]:
    """(gain, offset) of one channel of a calibration's JSON form: value = (counts - offset) * gain.

    Accepts {"channels": {name: {"gain", "offset"}}} or the same mapping at the top level.
    """
    table = calibration.get("channels", calibration)
    entry = table.get(name)
    if not isinstance(entry, dict) or "gain" not in entry or "offset" not in entry:
        raise CalibrationError(f"calibration has no gain/offset for channel {name!r}; re-run `finbench calibrate`")
    return float(entry["gain"]), float(entry["offset"])
