"""A finished gait recording -> what the planner learns from it: thrust and power means and their standard errors."""

from __future__ import annotations

import math
from pathlib import Path

from analysis.extract import extract_gait
from domain.recording.reader import read_recording

#: standard-error floors (a gait whose used cycles agree to the last digit still has this much noise)
MIN_SE = {"thrust_n": 1e-4, "power_w": 1e-4}


def standard_errors(row: dict[str, float]) -> dict[str, float]:
    """The planner's values from an extracted gait row: means and five-cycle standard errors (std / sqrt(n))."""
    n = max(int(row.get("cycles_used", 0)), 1)
    out = {}
    for name, std in (("thrust_n", "thrust_std_n"), ("power_w", "power_std_w")):
        s = float(row.get(std, math.nan))
        out[name] = float(row[name])
        out[f"{name}_se"] = max(s / math.sqrt(n) if math.isfinite(s) else MIN_SE[name], MIN_SE[name])
    out["cycles_used"] = n
    return out


def measure(path: str | Path) -> dict[str, float]:
    """Extract one finished gait recording (the analysis pipeline's own extraction, analysis.extract)."""
    return standard_errors(extract_gait(read_recording(Path(path))).gait)
