"""Quality flags for one gait: lost samples, saturation, short cycle count, amplitude short of command, spread."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: every flag name, in the order they are reported (dataset columns are flag_<name>)
FLAG_NAMES = (
    "sample_gap",
    "saturated",
    "short_cycles",
    "amplitude_short",
    "high_spread",
    "cycle_mismatch",
    "cycles_from_firmware",
)
ADC_MAX = 65535


@dataclass(frozen=True)
class Thresholds:
    """Where each flag trips (documented in docs/extraction.md)."""

    amplitude_ratio: float = 0.85  # measured / commanded amplitude below this -> amplitude_short
    amplitude_min_deg: float = 5.0  # commanded amplitudes smaller than this are not judged
    spread_abs_n: float = 0.03  # thrust cycle-to-cycle std above max(this, spread_rel * |mean|) -> high_spread
    spread_rel: float = 0.15
    saturation_fraction: float = 0.0  # more than this fraction of samples at an ADC rail -> saturated


def saturated(raw_counts: np.ndarray, fraction: float = 0.0) -> bool:
    """True when any channel sits at 0 or full scale for more than `fraction` of the samples."""
    if raw_counts.size == 0:
        return False
    at_rail = (raw_counts == 0) | (raw_counts == ADC_MAX)
    return bool(np.any(at_rail.mean(axis=0) > fraction))


def flags_for(
    *,
    samples_lost: int,
    link_errors: int,
    raw_counts: np.ndarray,
    cycles_used: int,
    cycles_wanted: int,
    cycles_detected: int,
    cycles_requested: int,
    commanded: tuple[float, float],
    measured: tuple[float, float],
    thrust_mean: float,
    thrust_std: float,
    cycles_disagree: bool,
    cycle_source: str,
    th: Thresholds | None = None,
) -> list[str]:
    """The names of every flag that applies, in FLAG_NAMES order."""
    th = th or Thresholds()
    out = []
    if samples_lost > 0 or link_errors > 0:
        out.append("sample_gap")
    if saturated(raw_counts, th.saturation_fraction):
        out.append("saturated")
    if cycles_used < cycles_wanted or cycles_detected < cycles_requested:
        out.append("short_cycles")
    if any(c >= th.amplitude_min_deg and m < th.amplitude_ratio * c for c, m in zip(commanded, measured, strict=True)):
        out.append("amplitude_short")
    if np.isfinite(thrust_std) and thrust_std > max(th.spread_abs_n, th.spread_rel * abs(thrust_mean)):
        out.append("high_spread")
    if cycles_disagree:
        out.append("cycle_mismatch")
    if cycle_source == "firmware":
        out.append("cycles_from_firmware")
    return out
