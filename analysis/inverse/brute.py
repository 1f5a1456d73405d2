"""Brute-force inverse optimum over the paper's dense grid (both directions), the reference for search quality."""

from __future__ import annotations

import numpy as np

from analysis.inverse.forward import ForwardModel
from analysis.inverse.losses import (
    DEFAULT_STEPS,
    StepSizes,
    Weights,
    nondimensional_thrust_loss,
    signed_kinematics,
    thrust_loss,
)
from analysis.inverse.risk import Guarded, Risk, for_search, validity_of
from analysis.inverse.space import BACKWARD, FORWARD, attainable

#: the paper's interpolation grid axes (domain.tables has the same): amplitudes 0-55 by 1 deg,
#: 0.75-2 Hz by 0.125 Hz, offsets -22.5..45 by 5.625 deg
GRID_AMPLITUDES = np.arange(56, dtype=float)
GRID_FREQUENCIES = 0.75 + 0.125 * np.arange(11)
GRID_OFFSETS = -22.5 + 5.625 * np.arange(13)


def dense_feasible_grid() -> np.ndarray:
    """Every attainable gait of the dense grid in both directions, (N, 5)."""
    f, s, p, o = np.meshgrid(GRID_FREQUENCIES, GRID_AMPLITUDES, GRID_AMPLITUDES, GRID_OFFSETS, indexing="ij")
    kin = np.column_stack([a.ravel() for a in (f, s, p, o)])
    kin = kin[attainable(kin[:, 0], kin[:, 1], kin[:, 2])]
    n = len(kin)
    return np.concatenate([np.column_stack([kin, np.full(n, FORWARD)]), np.column_stack([kin, np.full(n, BACKWARD)])])


class BruteForce:
    """The dense grid with its predictions computed once; each query is an exact arg-min over the grid."""

    def __init__(self, model: ForwardModel, steps: StepSizes = DEFAULT_STEPS, objective: str = "thrust",
                 chunk: int = 65536) -> None:
        self.gaits = dense_feasible_grid()
        # the search's feasible set: a model with a validity domain is searched inside it (Selector's default), so
        # its excluded gaits (NaN thrust: +inf loss) are excluded here too
        guarded = Guarded(model, Risk()) if validity_of(model) is not None else model
        parts = [for_search(guarded, self.gaits[i:i + chunk]) for i in range(0, len(self.gaits), chunk)]
        self.thrust = np.concatenate([t for t, _, _ in parts])
        self.power = np.concatenate([p for _, p, _ in parts])
        self.steps, self.objective = steps, objective

        self.scaled = signed_kinematics(self.gaits) / steps.as_array()
        self.switch = steps.direction_switch

    def losses(self, current: np.ndarray, target_n: float, weights: Weights) -> np.ndarray:
        """Eq. loss1 of every grid gait for this decision (same arithmetic as the search's evaluator)."""
        cur = np.asarray(current, float)
        z0 = signed_kinematics(cur) / self.steps.as_array()
        sq = np.einsum("ij,ij->i", self.scaled - z0, self.scaled - z0)
        if self.switch:
            sq = sq + (self.switch * (self.gaits[:, 4] != cur[4])) ** 2
        if self.objective == "eta":
            l_t = nondimensional_thrust_loss(target_n, self.thrust, self.power)
        else:
            l_t = thrust_loss(target_n, self.thrust)
        loss = weights.thrust * l_t + weights.kinematic * np.sqrt(sq) + weights.power * self.power
        return np.where(np.isfinite(loss), loss, np.inf)

    def optimum(self, current: np.ndarray, target_n: float, weights: Weights) -> tuple[np.ndarray, float]:
        """(gait (5,), loss) minimising Eq. loss1 over the grid for this decision."""
        loss = self.losses(current, target_n, weights)
        i = int(np.argmin(loss))
        return self.gaits[i].copy(), float(loss[i])
