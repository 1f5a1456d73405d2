"""A batch of inverse decisions and its loss evaluator: every candidate set goes through the model as one batch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.inverse.forward import ForwardModel
from analysis.inverse.losses import (
    StepSizes,
    kinematic_loss,
    nondimensional_thrust_loss,
    thrust_loss,
    total_loss,
)
from analysis.inverse.risk import for_search, pessimistic
from analysis.inverse.space import make_gaits


@dataclass(frozen=True)
class Problems:
    """B decisions solved together: current gaits (B, 5), targets (B,) N, weights (B, 3), shared step sizes.

    `objective` 'thrust' uses L_T (Eq. loss2) in Eq. loss1; 'eta' uses the non-dimensional L_eta of Eq. lossfom
    (v = 1 m/s) in its place.
    """

    current: np.ndarray
    target: np.ndarray
    weights: np.ndarray
    steps: StepSizes
    objective: str = "thrust"

    @property
    def size(self) -> int:
        """Number of decisions B."""
        return len(self.target)


@dataclass
class Scored:
    """Losses of M candidate gaits, each owned by one problem."""

    loss: np.ndarray
    thrust: np.ndarray
    power: np.ndarray


class Evaluator:
    """Scores candidate gaits for their problems; one call = one forward-model batch; counts the gaits."""

    def __init__(self, model: ForwardModel, problems: Problems) -> None:
        self.model = model
        self.problems = problems
        self.calls = 0
        self.gaits = 0

    def __call__(self, owner: np.ndarray, kin: np.ndarray, direction: np.ndarray) -> Scored:
        """Evaluate kinematics (M, 4) with directions (M,) for problems `owner` (M,) in one model call."""
        gaits = make_gaits(kin, direction)
        thrust, power, penalty = for_search(self.model, gaits)
        thrust = pessimistic(thrust, penalty, self.problems.target[owner])
        self.calls += 1
        self.gaits += len(gaits)
        return Scored(self.score(owner, gaits, thrust, power), thrust, power)

    def score(self, owner: np.ndarray, gaits: np.ndarray, thrust: np.ndarray, power: np.ndarray) -> np.ndarray:
        """Eq. loss1 for gaits whose predictions are known (no model call)."""
        p = self.problems
        if p.objective == "eta":
            l_t = nondimensional_thrust_loss(p.target[owner], thrust, power)
        else:
            l_t = thrust_loss(p.target[owner], thrust)
        l_k = kinematic_loss(p.current[owner], gaits, p.steps)
        loss = total_loss(p.weights[owner], l_t, l_k, power)
        return np.where(np.isfinite(loss), loss, np.inf)
