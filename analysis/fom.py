"""Figure of merit (paper Eq. fom1, fom4) and the non-dimensional loss (Eq. fom6), defined once for every user."""

from __future__ import annotations

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

#: distance from the stroke axis to the fin tip (m): root offset 0.03125 + span 0.15 (DESIGN.md section 4)
R_TIP_M = 0.18125


def tip_speed(stroke_amplitude_deg: ArrayLike, frequency_hz: ArrayLike, r_tip_m: float = R_TIP_M) -> np.ndarray:
    """Mean fin-tip speed (m/s): the tip sweeps 4 Phi degrees per cycle, v = 2 pi (4 Phi / 360) r_tip f."""
    return 2.0 * np.pi * (4.0 * np.asarray(stroke_amplitude_deg, float) / 360.0) * r_tip_m * np.asarray(frequency_hz)


def figure_of_merit(thrust_n: ArrayLike, power_w: ArrayLike, velocity_m_s: ArrayLike = 1.0) -> np.ndarray:
    """eta = F_avg v / P_avg (Eq. fom1; v = 1 m/s for relative comparison, or tip_speed() for Eq. fom4).

    NaN where the power is not positive (no meaningful efficiency).
    """
    p = np.asarray(power_w, float)
    num = np.asarray(thrust_n, float) * np.asarray(velocity_m_s, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(p > 0, num / p, np.nan)


def efficiency_loss(
    target_n: ArrayLike, predicted_n: ArrayLike, power_w: ArrayLike, velocity_m_s: ArrayLike = 1.0
) -> np.ndarray:
    """L_eta = |T_target - T_pred| v / P (Eq. fom6): thrust error made non-dimensional by the gait's power."""
    err = np.abs(np.asarray(target_n, float) - np.asarray(predicted_n, float))
    return figure_of_merit(err, power_w, velocity_m_s)


def r_tip_from(meta: dict | None = None, gaits: pd.DataFrame | None = None,
               r_tip_m: float | None = None) -> tuple[float, str]:
    """(r_tip in m, where it came from): the dataset's fin geometry if it has one, else `r_tip_m`, else R_TIP_M.

    Looked for in a gaits column `r_tip_m` (one value), meta.json's `fin.r_tip_m` or `fin_geometry.r_tip_m`
    (campaign metadata carried by the extraction), in that order.
    """
    if gaits is not None and "r_tip_m" in gaits.columns:
        values = gaits["r_tip_m"].dropna().unique()
        if len(values) == 1:
            return float(values[0]), "dataset (gaits.r_tip_m)"
    for key in ("fin", "fin_geometry"):
        section = (meta or {}).get(key)
        if isinstance(section, dict) and section.get("r_tip_m") is not None:
            return float(section["r_tip_m"]), f"dataset (meta.json {key}.r_tip_m)"
    if r_tip_m is not None:
        return float(r_tip_m), "command line (--r-tip)"
    return R_TIP_M, "default (root offset 0.03125 m + span 0.15 m)"


def add_fom_columns(gaits: pd.DataFrame, r_tip_m: float = R_TIP_M) -> pd.DataFrame:
    """A copy of a gaits table with the figure of merit added, measured amplitude first, commanded beside it.

    Columns: `tip_speed_m_s` (Eq. fom4 with the MEASURED stroke amplitude), `tip_speed_commanded_m_s`,
    `figure_of_merit` (Eq. fom1, v = 1 m/s), `figure_of_merit_tip` (v = measured tip speed) and
    `figure_of_merit_tip_commanded` (v from the commanded amplitude: outside Eq. 1 it inflates exactly the gaits that
    fail to reach their amplitude). Without a `measured_stroke_amplitude_deg` column the measured ones are NaN.
    """
    out = gaits.copy()
    f = out["frequency_hz"].to_numpy(float)
    if "measured_stroke_amplitude_deg" in out.columns:
        measured = out["measured_stroke_amplitude_deg"].to_numpy(float)
    else:
        measured = np.full(len(out), np.nan)
    out["tip_speed_m_s"] = tip_speed(measured, f, r_tip_m)
    out["tip_speed_commanded_m_s"] = tip_speed(out["stroke_amplitude_deg"].to_numpy(float), f, r_tip_m)
    out["figure_of_merit"] = figure_of_merit(out["thrust_n"], out["power_w"])
    out["figure_of_merit_tip"] = figure_of_merit(out["thrust_n"], out["power_w"], out["tip_speed_m_s"])
    out["figure_of_merit_tip_commanded"] = figure_of_merit(out["thrust_n"], out["power_w"],
                                                           out["tip_speed_commanded_m_s"])
    return out
