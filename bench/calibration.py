"""Sensor calibration: per-channel gain and zero, the nominal default, line fits, dated files and an age check."""

from __future__ import annotations

import datetime as dt
import json
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: ADC channel -> (unit, nominal zero counts, nominal units per count); firmware/sim/sensors.toml
NOMINAL: dict[str, tuple[str, float, float]] = {
    "stroke_pot": ("deg", 32768.0, 270 / 65536),
    "pitch_pot": ("deg", 32768.0, 270 / 65536),
    "load_x": ("N", 32768.0, 20 / 65536),
    "load_y": ("N", 32768.0, 20 / 65536),
    "load_z": ("N", 32768.0, 20 / 65536),
    "stroke_current": ("A", 32768.0, 10 / 65536),
    "pitch_current": ("A", 32768.0, 10 / 65536),
    "supply": ("V", 0.0, 6.6 / 65536),
}
FORMAT_VERSION = 1


class CalibrationError(ValueError):
    """A calibration file is missing, malformed or too old; the message names the file and the fix."""


@dataclass(frozen=True)
class ChannelCal:
    """value = (counts - offset) * gain (offset in counts); residual_rms in the channel's unit (0 for nominal)."""

    unit: str
    offset: float
    gain: float
    residual_rms: float = 0.0
    points: int = 0

    def to_units(self, counts: Any) -> Any:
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
        return self.source == "nominal"

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (files and recording metadata)."""
        return {"format_version": FORMAT_VERSION, "source": self.source, "created": self.created,
                "device_id": self.device_id, "notes": self.notes,
                "channels": {k: asdict(v) for k, v in self.channels.items()}}

    def age_days(self, now: dt.datetime) -> float:
        """Days since it was made (nominal: infinitely old is wrong, so 0: it never goes stale)."""
        if self.is_nominal or not self.created:
            return 0.0
        return (now - dt.datetime.fromisoformat(self.created)).total_seconds() / 86400


def nominal() -> Calibration:
    """The nominal ADC scaling, used when a campaign names no calibration file (recorded as "nominal")."""
    return Calibration({k: ChannelCal(unit, zero, gain) for k, (unit, zero, gain) in NOMINAL.items()})


def fit_channel(name: str, counts: np.ndarray, reference: np.ndarray) -> ChannelCal:
    """Least-squares line reference = (counts - zero) * gain over the reference points."""
    counts = np.asarray(counts, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(counts) < 2 or np.ptp(counts) == 0:
        raise CalibrationError(f"channel {name}: need at least two distinct reference points to fit a line")
    gain, intercept = np.polyfit(counts, reference, 1)
    residual = reference - (counts * gain + intercept)
    return ChannelCal(NOMINAL[name][0], float(-intercept / gain), float(gain),
                      float(np.sqrt(np.mean(residual**2))), len(counts))


def save(cal: Calibration, directory: str | Path, now: dt.datetime) -> Path:
    """Write `DIR/calibration-YYYYmmddTHHMMSSZ.json` atomically; return its path."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"calibration-{now.strftime('%Y%m%dT%H%M%SZ')}.json"
    if path.exists():
        raise CalibrationError(f"{path} exists; wait a second and calibrate again")
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump({**cal.to_dict(), "source": str(path)}, fh, indent=2, sort_keys=True)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def load(path: str | Path) -> Calibration:
    """Read a calibration file written by `finbench calibrate`."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        channels = {k: ChannelCal(**v) for k, v in doc["channels"].items()}
        created = doc["created"]
        dt.datetime.fromisoformat(created)
    except FileNotFoundError:
        raise CalibrationError(f"{path}: no such calibration file; run `finbench calibrate` or fix "
                               "calibration.file in the campaign") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise CalibrationError(f"{path}: not a finbench calibration file ({exc}); run `finbench calibrate` "
                               "again") from None
    missing = sorted(set(NOMINAL) - set(channels))
    if missing:
        raise CalibrationError(f"{path}: channels missing: {', '.join(missing)}; run `finbench calibrate` again")
    return Calibration(channels, str(path), created, doc.get("device_id", ""), doc.get("notes", {}))


def check_age(cal: Calibration, now: dt.datetime, max_age_days: float, on_stale: str) -> str | None:
    """None when fresh; a warning line when stale and `on_stale` is warn; raises when it is refuse."""
    age = cal.age_days(now)
    if age <= max_age_days:
        return None
    line = (f"calibration {cal.source} is {age:.1f} days old (limit {max_age_days:g}); "
            "run `finbench calibrate` and point calibration.file at the new file")
    if on_stale == "refuse":
        raise CalibrationError(line)
    return line
