"""Flap-cycle detection from the measured stroke angle (pitch or firmware cycles as fallbacks), and cycle choice."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import signal

#: below this measured half-range (deg) an angle is too small to time cycles from
MIN_SWING_DEG = 3.0


@dataclass(frozen=True)
class Cycles:
    """Start/end times (s) of steady cycles 1..N, keyed by the firmware's cycle numbering.

    `source` says what timed them: "stroke", "pitch" (stroke too small) or "firmware" (both too small).
    `missing` lists steady cycles no crossing was found for; `disagree` is True when the measurement and the
    firmware's cycle counter do not agree (count or period off by more than 10 %).
    """

    starts: np.ndarray
    ends: np.ndarray
    numbers: np.ndarray
    source: str
    lag_s: float
    missing: tuple[int, ...]
    disagree: bool


def lowpass(x: np.ndarray, fs: float, cutoff_hz: float, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass (scipy's sosfiltfilt, odd padding) along the last axis: no delay, so averages
    and phases are not biased. A 2-D x filters each row (the same values as one call per row).

    The steps are sosfiltfilt's own, in its order and on the same arrays (so the same floats, checked in
    tests/analysis/test_cycles_lowpass.py), with the filter and its initial state (sosfilt_zi, a linear solve) made
    once per (order, cutoff, rate) instead of once per call."""
    x = np.asarray(x, dtype=float)
    if np.shape(x)[-1] < 3 * (order + 1) * 2 or cutoff_hz >= fs / 2:
        return x
    sos, zi, edge = _butter(order, float(cutoff_hz), float(fs))
    if x.shape[-1] <= edge:  # sosfiltfilt's own refusal
        return signal.sosfiltfilt(sos, x)
    ext = np.concatenate((2 * x[..., 0:1] - x[..., edge:0:-1], x, 2 * x[..., -1:] - x[..., -2:-(edge + 2):-1]),
                         axis=-1)  # scipy.signal's odd_ext
    zi = zi.reshape([len(sos)] + [1] * (x.ndim - 1) + [2])
    y, _ = signal.sosfilt(sos, ext, zi=zi * ext[..., 0:1])
    y, _ = signal.sosfilt(sos, y[..., ::-1], zi=zi * y[..., -1:])
    return y[..., ::-1][..., edge:-edge]


@lru_cache(maxsize=64)
def _butter(order: int, cutoff_hz: float, fs: float) -> tuple[np.ndarray, np.ndarray, int]:
    """(sos, sosfilt_zi, pad length) of a Butterworth low-pass, as sosfiltfilt computes them."""
    sos = signal.butter(order, cutoff_hz, fs=fs, output="sos")
    taps = 2 * len(sos) + 1 - min(int((sos[:, 2] == 0).sum()), int((sos[:, 5] == 0).sum()))
    return sos, signal.sosfilt_zi(sos), 3 * taps


def upward_crossings(t: np.ndarray, x: np.ndarray, hysteresis: float) -> np.ndarray:
    """Times where x rises through 0, having been below -hysteresis since the last one (linear interpolation).

    Vectorised: among the samples that are below -hysteresis or at/above 0, a crossing is each one at/above 0
    whose predecessor in that list is below (the arming state machine, without a Python loop)."""
    below = x < -hysteresis
    idx = np.flatnonzero(below | (x >= 0))
    if len(idx) < 2:
        return np.zeros(0)
    hit = idx[1:][below[idx[:-1]] & ~below[idx[1:]]]
    hit = hit[hit > 0]
    j = hit - 1
    x0, x1 = x[j], x[hit]
    same = x1 == x0
    frac = np.where(same, 0.0, -x0 / np.where(same, 1.0, x1 - x0))
    return np.asarray(t[j] + frac * (t[hit] - t[j]), dtype=float)


def firmware_windows(t: np.ndarray, cycle: np.ndarray, n_cycles: int) -> tuple[np.ndarray, np.ndarray]:
    """Start/end times of firmware cycles 1..n_cycles from the per-sample cycle counter (NaN if absent): a cycle
    starts at its first sample and ends at the sample after its last (its last, at the end of the recording)."""
    starts = np.full(n_cycles, np.nan)
    ends = np.full(n_cycles, np.nan)
    pos = np.flatnonzero((cycle >= 1) & (cycle <= n_cycles))
    if not len(pos):
        return starts, ends
    k = np.asarray(cycle[pos], dtype=np.int64) - 1
    first = np.full(n_cycles, len(t), np.int64)
    last = np.full(n_cycles, -1, np.int64)
    np.minimum.at(first, k, pos)
    np.maximum.at(last, k, pos)
    seen = np.flatnonzero(last >= 0)
    starts[seen] = t[first[seen]]
    nxt = last[seen] + 1
    ends[seen] = np.where(nxt < len(t), t[np.minimum(nxt, len(t) - 1)], t[last[seen]])
    return starts, ends


def _swing(x: np.ndarray) -> float:
    if len(x) == 0:
        return 0.0
    lo, hi = np.percentile(x, [2, 98])
    return float(hi - lo) / 2.0


def detect_cycles(
    t: np.ndarray,
    stroke_deg: np.ndarray,
    pitch_deg: np.ndarray,
    cycle: np.ndarray,
    frequency_hz: float,
    n_cycles: int,
    fs: float,
    pitch_lead_deg: float = 90.0,
) -> Cycles:
    """Time steady cycles 1..n_cycles from the measured angles, checked against the firmware cycle counter.

    The measured angle lags the command (servo lag, larger outside the attainable region), so each measured
    cycle is the span between successive upward zero crossings of the low-passed angle, matched to the firmware
    cycle whose start it follows by one common lag. When the pitch times the cycles, its commanded lead over the
    stroke (`pitch_lead_deg`, analysis.kinematics.pitch_phase_deg) is taken out first, so only the servo lag is left.
    """
    period = 1.0 / frequency_hz
    fw_start, fw_end = firmware_windows(t, cycle, n_cycles)
    steady = (cycle >= 1) & (cycle <= n_cycles)
    source = "firmware"
    crossings = np.zeros(0)
    for name, x in (("stroke", stroke_deg), ("pitch", pitch_deg)):
        xs = lowpass(x, fs, min(4.0 * frequency_hz, fs / 4))
        centred = xs - np.mean(xs[steady]) if steady.any() else xs
        swing = _swing(centred[steady]) if steady.any() else 0.0
        if swing >= MIN_SWING_DEG:
            crossings = upward_crossings(t, centred, 0.25 * swing)
            source = name
            break
    if source == "firmware" or np.isnan(fw_start[0]):
        return _from_firmware(fw_start, fw_end, period, source_ok=source == "firmware")
    if source == "stroke":
        return _match(crossings, fw_start, period, source, n_cycles)
    return _pitch_timed(crossings, fw_start, fw_end, period, pitch_lead_deg, n_cycles)


def _pitch_timed(crossings: np.ndarray, fw_start: np.ndarray, fw_end: np.ndarray, period: float,
                 pitch_lead_deg: float, n_cycles: int) -> Cycles:
    """The stroke does not move: cycles are the firmware's, delayed by the servo lag measured on the pitch.

    The pitch crosses zero upwards a fraction (pitch_lead_deg / 360) of a period off the stroke phase, so the
    first or last of those crossings can fall in a ramp and be missed; one missing crossing is expected.
    """
    lead_s = ((pitch_lead_deg % 360.0) / 360.0) * period
    m = _match(crossings, fw_start - lead_s, period, "pitch", n_cycles)
    ok = ~np.isnan(fw_start)
    numbers = np.arange(1, n_cycles + 1)[ok]
    missing = tuple(int(k) for k in np.arange(1, n_cycles + 1)[~ok])
    periods_off = len(m.starts) and np.any(np.abs((m.ends - m.starts) - period) > 0.1 * period)
    disagree = bool(missing) or bool(periods_off) or len(m.missing) > 1
    return Cycles(fw_start[ok] + m.lag_s, fw_end[ok] + m.lag_s, numbers, "pitch", m.lag_s, missing, disagree)


def _from_firmware(fw_start: np.ndarray, fw_end: np.ndarray, period: float, source_ok: bool) -> Cycles:
    ok = ~np.isnan(fw_start)
    numbers = np.arange(1, len(fw_start) + 1)[ok]
    missing = tuple(int(k) for k in np.arange(1, len(fw_start) + 1)[~ok])
    return Cycles(fw_start[ok], fw_end[ok], numbers, "firmware", 0.0, missing, disagree=not source_ok)


def _match(crossings: np.ndarray, fw_start: np.ndarray, period: float, source: str, n_cycles: int) -> Cycles:
    t_ref = fw_start[0]
    # common lag of measured crossings behind the firmware cycle starts, folded into [-P/4, 3P/4)
    rel = (crossings - t_ref + 0.25 * period) % period - 0.25 * period
    near = crossings[(crossings >= t_ref - 0.25 * period) & (crossings <= t_ref + (n_cycles + 0.75) * period)]
    lag = float(np.median(rel[np.isin(crossings, near)])) if len(near) else 0.0
    # each cycle start k = 1..n_cycles + 1 (the last: the start of ramp-out, the end of the last cycle) takes the
    # crossing nearest where it is expected, if within a quarter period
    ks = np.arange(1, n_cycles + 2)
    if len(crossings):
        expected = t_ref + (ks - 1) * period + lag
        d = np.abs(crossings[None, :] - expected[:, None])
        j = np.argmin(d, axis=1)
        hit = d[np.arange(len(ks)), j] <= 0.25 * period
        starts_a, numbers_a = crossings[j[hit]], ks[hit]
    else:
        starts_a, numbers_a = np.zeros(0), np.zeros(0, int)
    pair = (numbers_a[1:] == numbers_a[:-1] + 1) & (numbers_a[:-1] <= n_cycles)  # consecutive starts: one cycle
    s, e, nums = starts_a[:-1][pair], starts_a[1:][pair], numbers_a[:-1][pair]
    s_a, e_a = np.asarray(s, dtype=float), np.asarray(e, dtype=float)
    periods_off = len(s_a) and np.any(np.abs((e_a - s_a) - period) > 0.1 * period)
    found = set(nums.tolist())
    missing = [k for k in range(1, n_cycles + 1) if k not in found]
    disagree = bool(periods_off) or bool(missing)
    return Cycles(s_a, e_a, np.asarray(nums, dtype=int), source, lag, tuple(missing), disagree)


def parse_keep(spec: str) -> tuple[int, int]:
    """'4-8' -> (4, 8): the inclusive range of steady cycles to keep."""
    try:
        lo_s, hi_s = spec.split("-")
        lo, hi = int(lo_s), int(hi_s)
    except ValueError:
        raise ValueError(f"cycle range {spec!r} must look like 4-8 (first-last, inclusive)") from None
    if lo < 1 or hi < lo:
        raise ValueError(f"cycle range {spec!r}: need 1 <= first <= last")
    return lo, hi


def choose(cycles: Cycles, keep: tuple[int, int]) -> np.ndarray:
    """Boolean mask over cycles.numbers: which detected cycles fall in the kept range."""
    return (cycles.numbers >= keep[0]) & (cycles.numbers <= keep[1])
