"""The calibrated topic /fin/calibrated: kept samples in engineering units (deg, N, A, V, W), one message each.

Outside tools plot one value per message against its log time (Foxglove's Plot panel, Rerun), so the topic has one
CalibratedSample per kept sample, not packed blocks. It is a view for people: the raw counts of /fin/samples stay the
source of truth for extraction and replay. The conversion is the extraction's (analysis.units.to_signals): the
recording's calibration, with the load-cell zeros from the gait's TARE when there is one, and P = V I_stroke +
V I_pitch (paper Eq. 2). The writer keeps every Nth sample (sample index divisible by N, N from `calibrated_hz`
and the sample rate) and writes them when the file is finished, once the gait's tare is known.
"""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from domain.calibration import CalibrationError, channel_constants
from domain.channels import CHANNELS, TARE_FIELDS
from domain.recording import schemas

TOPIC = "/fin/calibrated"
#: the default rate of the topic (Hz): 20+ points a cycle for gaits up to 2 Hz, +28 % file size at 200 Hz sampling
#: and +7.4 % at the campaign default 1 kHz (docs/architecture.md, "Recording format"); 0 switches the topic off
CALIBRATED_HZ = 40.0
UNITS = schemas.CALIBRATED_UNITS


def every_nth(period_us: float, calibrated_hz: float) -> int:
    """Keep every Nth sample so the topic's rate is at most `calibrated_hz`; 0: no topic."""
    if calibrated_hz <= 0 or period_us <= 0:
        return 0
    return max(1, math.ceil(1e6 / period_us / calibrated_hz - 1e-9))


def channel_metadata(every: int, period_us: float) -> dict[str, str]:
    """What the /fin/calibrated channel says of itself (MCAP channel metadata: string to string)."""
    return {"units": json.dumps(UNITS), "every_nth_sample": str(every),
            "rate_hz": f"{1e6 / period_us / every:g}", "source": "/fin/samples counts, recording calibration and tare"}


def values(calibration: dict[str, Any], tare: dict[str, Any] | None, raw: dict[str, np.ndarray]
           ) -> dict[str, np.ndarray]:
    """Sample fields (ADC counts, cdeg) -> CALIBRATED_UNITS names (float64), as the extraction converts them.

    Raises CalibrationError when the calibration lacks a channel (the extraction refuses such a file too).
    """
    out: dict[str, np.ndarray] = {}
    for ch in CHANNELS:
        gain, offset = channel_constants(calibration, ch.field)
        if tare is not None and ch.field in TARE_FIELDS and tare.get("samples", 0) > 0:
            offset = float(tare[TARE_FIELDS[ch.field]])
        out[ch.signal] = (np.asarray(raw[ch.field], dtype=np.float64) - offset) * gain
    out["cmd_stroke_deg"] = np.asarray(raw["cmd_stroke"], dtype=np.float64) / 100.0
    out["cmd_pitch_deg"] = np.asarray(raw["cmd_pitch"], dtype=np.float64) / 100.0
    out["power_w"] = out["supply_v"] * out["stroke_current_a"] + out["supply_v"] * out["pitch_current_a"]
    return out


def messages(calibration: dict[str, Any], tare: dict[str, Any] | None, index: np.ndarray, t_us: np.ndarray,
             raw: dict[str, np.ndarray]) -> list[tuple[float, bytes]] | None:
    """(device time in us, serialized CalibratedSample) per kept sample; None when the calibration cannot convert."""
    try:
        v = values(calibration, tare, raw)
    except CalibrationError:
        return None
    cls = schemas.CalibratedSample
    out = []
    columns = {name: v[name].astype(np.float32).tolist() for name in UNITS}
    cycle = np.asarray(raw["cycle"]).tolist()
    for i in range(len(index)):
        msg = cls(sample_index=int(index[i]), cycle=int(cycle[i]), **{name: columns[name][i] for name in UNITS})
        out.append((float(t_us[i]), msg.SerializeToString()))
    return out
