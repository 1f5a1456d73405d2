"""Sensor calibration: the reference-point procedure, per-channel gain and zero fits, nominal default, dated files."""

from __future__ import annotations

import datetime as dt
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from domain.calibration import Calibration, CalibrationError, ChannelCal, nominal
from domain.channels import BY_FIELD, FIELDS

__all__ = ["Calibration", "CalibrationError", "ChannelCal", "nominal", "fit_points", "load", "save", "check_age"]

G = 9.81  #: m/s^2: a reference mass m hung on an axis loads it with m * G newtons
MAX_GAIN_DEVIATION = 0.2  #: a fitted gain this far from nominal means the reference points were not set
APPROACH_DEG = 5.0  #: a pot point is approached from this far away, always from the side the sweep moves from
POT_REFS_DEG = (-45.0, 0.0, 45.0)
MASSES_G = (0.0, 250.0, 500.0)  #: up to 4.9 N: the span keeps zero drift during the sweep small against it
ZERO_CHANNELS = ("stroke_current", "pitch_current")


def fit_channel(name: str, counts: np.ndarray, reference: np.ndarray) -> ChannelCal:
    """Least-squares line reference = (counts - zero) * gain over the reference points."""
    counts = np.asarray(counts, dtype=np.float64)
    reference = np.asarray(reference, dtype=np.float64)
    if len(counts) < 2 or np.ptp(counts) == 0:
        raise CalibrationError(f"channel {name}: need at least two distinct reference points to fit a line")
    gain, intercept = np.polyfit(counts, reference, 1)
    residual = reference - (counts * gain + intercept)
    return ChannelCal(BY_FIELD[name].unit, float(-intercept / gain), float(gain),
                      float(np.sqrt(np.mean(residual**2))), len(counts))


@dataclass(frozen=True)
class Point:
    """One reference point: `channel` is set to `reference` (deg or N); `approach` +1 / -1 for a pot point reached
    moving up / down (backlash), 0 for a load, and for the zero-current point (channel "current")."""

    channel: str
    reference: float
    approach: int = 0

    def instruction(self) -> str:
        """What the technician is asked to do (one line)."""
        if self.channel == "current":
            return "unpower the motors (zero current)"
        if self.approach:
            way, side = ("up", "below") if self.approach > 0 else ("down", "above")
            return f"set the {self.channel.split('_')[0]} to {self.reference:g} deg, moving {way} to it from {side}"
        return f"hang {self.reference / G * 1000:.0f} g on the {self.channel[-1]} axis (0 = nothing)"


def procedure() -> list[Point]:
    """The points in order. Each pot is swept up then down, every point reached in the sweep's direction, so the
    pot's backlash offsets the two sweeps equally and cancels in the fit; each load-cell axis gets 0, 250, 500, 250,
    0 g, which cancels a linear zero drift in the fitted gain; then zero current with the motors unpowered."""
    points: list[Point] = []
    for pot in ("stroke_pot", "pitch_pot"):
        points += [Point(pot, r, +1) for r in POT_REFS_DEG]
        points += [Point(pot, r, -1) for r in reversed(POT_REFS_DEG)]
    for axis in ("load_x", "load_y", "load_z"):
        masses = list(MASSES_G) + list(reversed(MASSES_G[:-1]))
        points += [Point(axis, m * G / 1000, 0) for m in masses]
    return points + [Point("current", 0.0)]


def fit_points(points: list[Point], counts: list[dict[str, float]], notes: dict[str, Any] | None = None,
               created: str = "", device_id: str = "") -> Calibration:
    """The calibration from the mean counts measured at each point (same order as `points`): a line per pot and
    load-cell axis, the current zeros from the zero-current point, the nominal supply divider."""
    channels: dict[str, ChannelCal] = {}
    for name in ("stroke_pot", "pitch_pot", "load_x", "load_y", "load_z"):
        idx = [i for i, pt in enumerate(points) if pt.channel == name]
        c = fit_channel(name, np.array([counts[i][name] for i in idx]), np.array([points[i].reference for i in idx]))
        deviation = c.gain / BY_FIELD[name].per_count - 1
        if not abs(deviation) <= MAX_GAIN_DEVIATION:
            raise CalibrationError(f"channel {name}: fitted gain {c.gain:.4g} is {deviation:+.0%} off nominal; were "
                                   "the reference points really set? Nothing written; calibrate again")
        channels[name] = c
    zero = next(i for i, pt in enumerate(points) if pt.channel == "current")
    for name in ZERO_CHANNELS:
        channels[name] = ChannelCal(BY_FIELD[name].unit, counts[zero][name], BY_FIELD[name].per_count, 0.0, 1)
    supply = BY_FIELD["supply"]
    channels["supply"] = ChannelCal(supply.unit, supply.zero_counts, supply.per_count)
    return Calibration(channels, "", created, device_id, notes or {})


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
    except IsADirectoryError:
        raise CalibrationError(f"{path}: a directory, not a calibration file; point calibration.file at the "
                               "JSON file `finbench calibrate` wrote") from None
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read the calibration file ({exc.strerror})") from None
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise CalibrationError(f"{path}: not a finbench calibration file ({exc}); run `finbench calibrate` "
                               "again") from None
    missing = sorted(set(FIELDS) - set(channels))
    if missing:
        raise CalibrationError(f"{path}: channels missing: {', '.join(missing)}; run `finbench calibrate` again")
    bad = sorted(name for name, c in channels.items() if not _usable(c))  # a string gain was a traceback in run
    if bad:
        raise CalibrationError(f"{path}: channel(s) {', '.join(bad)} without a finite non-zero gain and a finite "
                               "offset; run `finbench calibrate` again")
    return Calibration(channels, str(path), created, doc.get("device_id", ""), doc.get("notes", {}))


def _usable(c: ChannelCal) -> bool:
    """A channel's gain and offset are numbers (not bool), finite, and the gain is not 0 (every value would be 0)."""
    numbers = all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                  for x in (c.gain, c.offset))
    return numbers and c.gain != 0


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
