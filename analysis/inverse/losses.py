"""The inverse loss (paper Eq. loss1-loss3, lossfom): weights, equivalent step sizes, L_T, L_K, L_P, L_eta."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from analysis.fom import efficiency_loss

WEIGHT_SUM_TOLERANCE = 1e-9


@dataclass(frozen=True)
class Weights:
    """(w_T, w_K, w_P) of Eq. loss1; Eq. weights1 requires three non-negative numbers summing to 1."""

    thrust: float
    kinematic: float
    power: float

    def __post_init__(self) -> None:
        values = (self.thrust, self.kinematic, self.power)
        if any(not math.isfinite(v) or v < 0 for v in values):
            raise ValueError(f"weights must be non-negative numbers, got (w_T, w_K, w_P) = {values}")
        if abs(sum(values) - 1.0) > WEIGHT_SUM_TOLERANCE:
            raise ValueError(f"weights must sum to 1 (Eq. weights1), got {values} summing to {sum(values):.12g}")

    @classmethod
    def parse(cls, text: str) -> Weights:
        """From 'WT,WK,WP' (e.g. '0.8,0,0.2'); a clear ValueError for anything else."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 3:
            raise ValueError(f"weights must be three comma-separated numbers WT,WK,WP, got {text!r}")
        try:
            return cls(*(float(p) for p in parts))
        except ValueError as exc:
            if "weights" in str(exc):
                raise
            raise ValueError(f"weights must be three comma-separated numbers WT,WK,WP, got {text!r}") from None

    def as_array(self) -> np.ndarray:
        """(3,) array w_T, w_K, w_P."""
        return np.array([self.thrust, self.kinematic, self.power])


@dataclass(frozen=True)
class StepSizes:
    """Equivalent step sizes s_i of Eq. loss3: a change of s_i in kinematic i costs one unit of L_K.

    The paper leaves them to the user; the defaults are our choice (docs/inverse.md). `direction_switch` is an
    extra cost, in L_K units, added in quadrature when the proposed gait flaps the other way (default 0: the
    switch is already priced by the signed pitch, see kinematic_loss).
    """

    frequency_hz: float = 0.25
    stroke_deg: float = 10.0
    pitch_deg: float = 10.0
    offset_deg: float = 22.5
    direction_switch: float = 0.0

    def __post_init__(self) -> None:
        steps = np.append(self.as_array(), self.direction_switch)
        if not np.all(np.isfinite(steps)) or min(self.as_array()) <= 0 or self.direction_switch < 0:
            raise ValueError(f"step sizes must be positive finite numbers (direction_switch non-negative), got {self}")

    @classmethod
    def parse(cls, text: str) -> StepSizes:
        """From 'SF,SSTROKE,SPITCH,SOFFSET' (four positive numbers)."""
        parts = text.split(",")
        if len(parts) != 4:
            raise ValueError(f"step sizes must be four numbers SF,SSTROKE,SPITCH,SOFFSET, got {text!r}")
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise ValueError(f"step sizes must be four numbers SF,SSTROKE,SPITCH,SOFFSET, got {text!r}") from None
        return cls(*values)

    def as_array(self) -> np.ndarray:
        """(4,) array of the continuous kinematics' step sizes, gait-array column order."""
        return np.array([self.frequency_hz, self.stroke_deg, self.pitch_deg, self.offset_deg])


DEFAULT_STEPS = StepSizes()


def signed_kinematics(gaits: np.ndarray) -> np.ndarray:
    """(..., 4) kinematics with the pitch amplitude negated for backward gaits.

    A backward gait is its forward twin with the pitch phase moved half a cycle, i.e. pitch -Theta sin(wt + delta):
    in the signed coordinate the two directions meet at pitch 0, where they are the same motion.
    """
    g = np.asarray(gaits, float)
    out = g[..., :4].copy()
    out[..., 2] *= 1.0 - 2.0 * g[..., 4]
    return out


def thrust_loss(target_n: ArrayLike, thrust_n: ArrayLike) -> np.ndarray:
    """L_T = |T_target - T_pred| (Eq. loss2), N."""
    return np.abs(np.asarray(target_n, float) - np.asarray(thrust_n, float))


def kinematic_loss(current: np.ndarray, proposed: np.ndarray, steps: StepSizes = DEFAULT_STEPS) -> np.ndarray:
    """L_K (Eq. loss3): Euclidean distance between gaits in the space scaled by the step sizes.

    `current` and `proposed` broadcast against each other ((5,) or (..., 5)). Pitch is signed by direction
    (signed_kinematics), so reversing a gait of pitch Theta costs 2 Theta / s_pitch, plus
    steps.direction_switch in quadrature.
    """
    cur, prop = np.asarray(current, float), np.asarray(proposed, float)
    diff = (signed_kinematics(prop) - signed_kinematics(cur)) / steps.as_array()
    sq = np.sum(diff * diff, axis=-1)
    if steps.direction_switch:
        sq = sq + (steps.direction_switch * (prop[..., 4] != cur[..., 4])) ** 2
    return np.sqrt(sq)


def nondimensional_thrust_loss(target_n: ArrayLike, thrust_n: ArrayLike, power_w: ArrayLike) -> np.ndarray:
    """L_eta of Eq. lossfom with v = 1 m/s (analysis.fom.efficiency_loss); +inf where the power is not positive."""
    out = efficiency_loss(target_n, thrust_n, power_w, 1.0)
    return np.where(np.isnan(out), np.inf, out)


def total_loss(
    weights: np.ndarray, l_thrust: np.ndarray, l_kin: np.ndarray, l_power: np.ndarray
) -> np.ndarray:
    """L = w_T L_T + w_K L_K + w_P L_P (Eq. loss1); weights (..., 3) broadcast against the losses."""
    w = np.asarray(weights, float)
    return w[..., 0] * l_thrust + w[..., 1] * l_kin + w[..., 2] * l_power
