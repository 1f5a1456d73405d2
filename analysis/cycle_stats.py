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

    @cached_property
    def power_w(self) -> np.ndarray:
        """Instantaneous electrical power, P = V I_stroke + V I_pitch (paper Eq. 2), computed once per gait."""
        return power_w(self.supply_v, self.stroke_current_a, self.pitch_current_a)

    @cached_property
    def smoothed(self) -> dict[str, np.ndarray]:
        """Zero-phase low-passed angle, thrust and power histories, computed once per gait (one filter call over
        the four rows: the same values as four calls, in about half the time)."""
        names = ("stroke_deg", "pitch_deg", "thrust_n", "power_w")
        rows = lowpass(np.stack([np.asarray(getattr(self, n), dtype=float) for n in names]), self.fs,
                       HISTORY_CUTOFF_HZ)
        return dict(zip(names, rows, strict=True))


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


def cycle_values_many(sig: Signals, starts: np.ndarray, ends: np.ndarray, frequency_hz: float
                      ) -> list[dict[str, float]]:
    """cycle_values of every cycle (start_i, end_i) at once: the cycles that span the same number of samples are
    reduced as one matrix, row by row along the contiguous axis, so every value is the one cycle_values gives (the
    same sums in the same order), with a few numpy calls per distinct length instead of ~20 per cycle."""
    n = len(sig.t)
    i0 = np.searchsorted(sig.t, np.asarray(starts, float), "left")
    i1 = np.searchsorted(sig.t, np.asarray(ends, float), "left")
    length = np.minimum(np.maximum(i1, i0 + 1), n) - i0
    out: list[dict[str, float]] = [{} for _ in range(len(i0))]
    stroke_all, pitch_all = sig.smoothed["stroke_deg"], sig.smoothed["pitch_deg"]
    for span in np.unique(length).tolist():
        rows = np.flatnonzero(length == span)
        if span < 1:
            for r in rows.tolist():
                out[r] = cycle_values(sig, float(starts[r]), float(ends[r]), frequency_hz)
            continue
        idx = i0[rows][:, None] + np.arange(span)
        means = {name: np.mean(getattr(sig, name)[idx], axis=1) for name in VALUE_NAMES}
        stroke, pitch = stroke_all[idx], pitch_all[idx]
        amp_s = np.max(stroke, axis=1) - np.min(stroke, axis=1)
        amp_p = np.max(pitch, axis=1) - np.min(pitch, axis=1)
        w = np.exp(-2j * np.pi * frequency_hz * sig.t[idx])
        xs = np.sum((stroke - stroke.mean(axis=1, keepdims=True)) * w, axis=1)
        xp = np.sum((pitch - pitch.mean(axis=1, keepdims=True)) * w, axis=1)
        for k, r in enumerate(rows.tolist()):
            vals = {name: float(means[name][k]) for name in VALUE_NAMES}
            vals["stroke_amplitude_deg"] = float(amp_s[k]) / 2.0
            vals["pitch_amplitude_deg"] = float(amp_p[k]) / 2.0
            vals["pitch_lead_deg"] = _lead_deg(xs[k], xp[k])
            out[r] = vals
    return out


def _lead_deg(xs: complex, xp: complex) -> float:
    """phase_offset_deg's last step from the two Fourier sums."""
    if abs(xs) < 1e-9 or abs(xp) < 1e-9:
        return float("nan")
    d = float(np.degrees(np.angle(xp) - np.angle(xs)))
    return -((-d + 180.0) % 360.0 - 180.0)


def resample_cycle(sig: Signals, start: float, end: float, bins: int) -> dict[str, np.ndarray]:
    """One cycle on a fixed phase grid (bin centres) for stroke, pitch, thrust and power, zero-phase filtered."""
    phase = (np.arange(bins) + 0.5) / bins
    when = start + phase * (end - start)
    out = {"phase": phase}
    for name, x in sig.smoothed.items():
        out[name] = np.interp(when, sig.t, x)
    return out


def resample_cycles(sig: Signals, starts: list[float], ends: list[float], bins: int
                    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """resample_cycle of several cycles at once: (the phase grid, name -> (cycles, bins) matrix), one np.interp call
    per signal instead of one per signal and cycle (the same values: each point is interpolated on its own)."""
    phase = (np.arange(bins) + 0.5) / bins
    start = np.asarray(starts, dtype=float)[:, None]
    when = start + phase * (np.asarray(ends, dtype=float)[:, None] - start)
    return phase, {name: np.interp(when.ravel(), sig.t, x).reshape(when.shape) for name, x in sig.smoothed.items()}
