"""Figure of merit (paper Eq. fom1, fom4) and the non-dimensional loss (Eq. fom6), defined once for every user."""

from __future__ import annotations

import numpy as np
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
