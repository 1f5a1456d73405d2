"""The gait's commanded kinematics, the one Python statement of the firmware's formula (firmware/core/fin_gait.c)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: pitch leads stroke by this much at SPO = 0 (docs/architecture.md, "the meaning of the stroke-pitch offset")
PITCH_LEAD_AT_ZERO_SPO_DEG = 90.0
#: a backward gait adds half a cycle to the pitch phase
BACKWARD_EXTRA_DEG = 180.0


def pitch_phase_deg(offset_deg: ArrayLike, direction: ArrayLike) -> np.ndarray:
    """delta (deg) in theta = Theta sin(2 pi f t + delta): 90 + SPO forward, 270 + SPO backward."""
    return PITCH_LEAD_AT_ZERO_SPO_DEG + np.asarray(offset_deg, float) + BACKWARD_EXTRA_DEG * np.asarray(direction)


def commanded_angles(
    stroke_deg: ArrayLike, pitch_deg: ArrayLike, offset_deg: ArrayLike, direction: ArrayLike, phase: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Steady-cycle stroke and pitch (deg) at cycle phases in [0, 1); inputs broadcast (e.g. (N,1) gaits x (B,))."""
    w = 2.0 * np.pi * np.asarray(phase, float)
    delta = np.radians(pitch_phase_deg(offset_deg, direction))
    return np.asarray(stroke_deg) * np.sin(w), np.asarray(pitch_deg) * np.sin(w + delta)


def spo_from_pitch_lead(lead_deg: ArrayLike, direction: ArrayLike) -> np.ndarray:
    """A measured pitch lead over stroke (deg) expressed as a stroke-pitch offset, wrapped to (-180, 180]."""
    spo = np.asarray(lead_deg, float) - pitch_phase_deg(0.0, direction)
    return 180.0 - (180.0 - spo) % 360.0
