"""Per-cycle values of one gait: means, power (Eq. 2), measured amplitudes and phase offset, phase resampling."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from analysis.cycles import lowpass

#: low-pass for time histories: above the 2 Hz flap's harmonics, below the 25-40 Hz load-cell mount resonance
HISTORY_CUTOFF_HZ = 15.0
VALUE_NAMES = ("thrust_n", "lift_n", "side_n", "stroke_current_a", "pitch_current_a", "power_w")


@dataclass(frozen=True)
class Signals:
    """One gait's samples in physical units on a uniform time base (s)."""

    t: np.ndarray
    stroke_deg: np.ndarray
    pitch_deg: np.ndarray
    thrust_n: np.ndarray
    lift_n: np.ndarray
    side_n: np.ndarray
    stroke_current_a: np.ndarray
    pitch_current_a: np.ndarray
    supply_v: np.ndarray
    cycle: np.ndarray
    fs: float

    @property
    def power_w(self) -> np.ndarray:
        """Instantaneous electrical power, P = V I_stroke + V I_pitch (paper Eq. 2)."""
        return power_w(self.supply_v, self.stroke_current_a, self.pitch_current_a)

    @cached_property
    def smoothed(self) -> dict[str, np.ndarray]:
        """Zero-phase low-passed angle, thrust and power histories, computed once per gait."""
        names = ("stroke_deg", "pitch_deg", "thrust_n", "power_w")
        return {n: lowpass(getattr(self, n), self.fs, HISTORY_CUTOFF_HZ) for n in names}


def power_w(supply_v: np.ndarray, stroke_current_a: np.ndarray, pitch_current_a: np.ndarray) -> np.ndarray:
    """Paper Eq. 2: P = I_phi V + I_theta V."""
    return supply_v * stroke_current_a + supply_v * pitch_current_a


def _span(sig: Signals, start: float, end: float) -> slice:
    i0 = int(np.searchsorted(sig.t, start, "left"))
    i1 = int(np.searchsorted(sig.t, end, "left"))
    return slice(i0, max(i1, i0 + 1))


def amplitude(x: np.ndarray) -> float:
    """Half the peak-to-peak of a (filtered) angle over a cycle."""
    return float(np.max(x) - np.min(x)) / 2.0 if len(x) else 0.0


def phase_offset_deg(t: np.ndarray, stroke: np.ndarray, pitch: np.ndarray, frequency_hz: float) -> float:
    """Phase of pitch ahead of stroke at the flap frequency, in degrees of the cycle, wrapped to (-180, 180].

    This is the raw lead; analysis.kinematics.spo_from_pitch_lead turns it into a stroke-pitch offset.
    """
    w = np.exp(-2j * np.pi * frequency_hz * t)
    xs = np.sum((stroke - stroke.mean()) * w)
    xp = np.sum((pitch - pitch.mean()) * w)
    if abs(xs) < 1e-9 or abs(xp) < 1e-9:
        return float("nan")
    d = float(np.degrees(np.angle(xp) - np.angle(xs)))
    return -((-d + 180.0) % 360.0 - 180.0)


def cycle_values(sig: Signals, start: float, end: float, frequency_hz: float) -> dict[str, float]:
    """Means of every value over one cycle, and the measured amplitudes and phase offset."""
    s = _span(sig, start, end)
    out = {name: float(np.mean(getattr(sig, name)[s])) for name in VALUE_NAMES}
    stroke = sig.smoothed["stroke_deg"][s]
    pitch = sig.smoothed["pitch_deg"][s]
    out["stroke_amplitude_deg"] = amplitude(stroke)
    out["pitch_amplitude_deg"] = amplitude(pitch)
    out["pitch_lead_deg"] = phase_offset_deg(sig.t[s], stroke, pitch, frequency_hz)
    return out


def resample_cycle(sig: Signals, start: float, end: float, bins: int) -> dict[str, np.ndarray]:
    """One cycle on a fixed phase grid (bin centres) for stroke, pitch, thrust and power, zero-phase filtered."""
    phase = (np.arange(bins) + 0.5) / bins
    when = start + phase * (end - start)
    out = {"phase": phase}
    for name, x in sig.smoothed.items():
        out[name] = np.interp(when, sig.t, x)
    return out
