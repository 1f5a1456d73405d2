"""Eq. 1 of the paper, the attainable region: stroke < 97 - 30 f and pitch < 75 - 26 f (commanded amplitudes, deg).

The one definition of the rule (docs/architecture.md, "One definition site"); firmware/core/generated/fin_domain.h
carries the same coefficients, written from this module by `python -m domain.codegen`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

#: (intercept deg, slope deg/Hz) of each amplitude's limit: amplitude < intercept - slope * f
STROKE_LIMIT = (97.0, 30.0)
PITCH_LIMIT = (75.0, 26.0)


def limits(frequency_hz: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1's (stroke, pitch) bounds in degrees at each frequency: 97 - 30 f and 75 - 26 f."""
    f = np.asarray(frequency_hz, float)
    return STROKE_LIMIT[0] - STROKE_LIMIT[1] * f, PITCH_LIMIT[0] - PITCH_LIMIT[1] * f


def attainable(frequency_hz: ArrayLike, stroke_deg: ArrayLike, pitch_deg: ArrayLike) -> np.ndarray:
    """Whether each commanded gait is inside Eq. 1, vectorised (amplitude 0, at rest, counts as inside)."""
    s_max, p_max = limits(frequency_hz)
    s = np.asarray(stroke_deg, float)
    p = np.asarray(pitch_deg, float)
    return (s >= 0) & (s < s_max) & (p >= 0) & (p < p_max)


def describe() -> str:
    """Eq. 1 as people read it: 'stroke < 97 - 30 f, pitch < 75 - 26 f'."""
    return (f"stroke < {STROKE_LIMIT[0]:g} - {STROKE_LIMIT[1]:g} f, "
            f"pitch < {PITCH_LIMIT[0]:g} - {PITCH_LIMIT[1]:g} f")
