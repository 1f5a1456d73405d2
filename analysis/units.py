"""Raw sample counts -> physical units with a recording's calibration and its gait's load-cell tare."""

from __future__ import annotations

import numpy as np

from analysis.cycle_stats import Signals
from domain.calibration import channel_constants
from domain.channels import CHANNELS, TARE_FIELDS
from domain.recording.reader import Recording


def to_signals(rec: Recording, use_tare: bool = True) -> Signals:
    """The recording's samples in physical units; load-cell offsets from the gait's TARE when present."""
    cal = rec.calibration
    values: dict[str, np.ndarray] = {}
    for ch in CHANNELS:
        gain, offset = channel_constants(cal, ch.field)
        if use_tare and rec.tare is not None and ch.field in TARE_FIELDS and rec.tare.get("samples", 0) > 0:
            offset = float(rec.tare[TARE_FIELDS[ch.field]])
        values[ch.signal] = (rec.raw[ch.field].astype(np.float64) - offset) * gain
    period_us = float(np.median(np.diff(rec.t_us))) if len(rec.t_us) > 1 else 1000.0
    return Signals(t=rec.t_us / 1e6, cycle=rec.raw["cycle"].astype(np.int64), fs=1e6 / period_us, **values)
