"""Raw sample counts -> physical units with a recording's calibration and its gait's load-cell tare."""

from __future__ import annotations

from typing import Any

import numpy as np

from analysis.cycle_stats import Signals
from analysis.recordings import Recording

#: sample field -> Signals attribute
CHANNELS = {
    "stroke_pot": "stroke_deg",
    "pitch_pot": "pitch_deg",
    "load_x": "thrust_n",
    "load_y": "lift_n",
    "load_z": "side_n",
    "stroke_current": "stroke_current_a",
    "pitch_current": "pitch_current_a",
    "supply": "supply_v",
}
_TARE = {"load_x": "offset_x", "load_y": "offset_y", "load_z": "offset_z"}


class CalibrationError(ValueError):
    """The recording's calibration lacks a channel."""


def channel_constants(calibration: dict[str, Any], name: str) -> tuple[float, float]:
    """(gain, offset) of one channel: value = (counts - offset) * gain.

    Accepts {"channels": {name: {"gain", "offset"}}} or the same mapping at the top level.
    """
    table = calibration.get("channels", calibration)
    entry = table.get(name)
    if not isinstance(entry, dict) or "gain" not in entry or "offset" not in entry:
        raise CalibrationError(f"calibration has no gain/offset for channel {name!r}")
    return float(entry["gain"]), float(entry["offset"])


def to_signals(rec: Recording, use_tare: bool = True) -> Signals:
    """The recording's samples in physical units; load-cell offsets from the gait's TARE when present."""
    cal = rec.calibration
    values: dict[str, np.ndarray] = {}
    for field, attr in CHANNELS.items():
        gain, offset = channel_constants(cal, field)
        if use_tare and rec.tare is not None and field in _TARE and rec.tare.get("samples", 0) > 0:
            offset = float(rec.tare[_TARE[field]])
        values[attr] = (rec.raw[field].astype(np.float64) - offset) * gain
    period_us = float(np.median(np.diff(rec.t_us))) if len(rec.t_us) > 1 else 1000.0
    return Signals(t=rec.t_us / 1e6, cycle=rec.raw["cycle"].astype(np.int64), fs=1e6 / period_us, **values)
