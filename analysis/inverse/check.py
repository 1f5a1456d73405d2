"""Search quality against the brute force: random (current gait, target, weights) cases and the loss ratio."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.inverse.brute import BruteForce
from analysis.inverse.losses import Weights
from analysis.inverse.search import Selector
from analysis.inverse.space import sample_feasible

#: a search "meets" the brute force when L_search <= (1 + QUALITY_TOLERANCE) L_brute
QUALITY_TOLERANCE = 0.01


@dataclass(frozen=True)
class Cases:
    """n random decisions: current gaits (n, 5), targets (n,) N uniform on [-1.2, 1.2], weights (n, 3)."""

    current: np.ndarray
    target: np.ndarray
    weights: np.ndarray


def random_cases(seed: int, n: int) -> Cases:
    """Current gaits uniform over the feasible set (either direction), weights uniform over the simplex."""
    rng = np.random.default_rng(seed)
    kin = sample_feasible(rng, n)
    direction = rng.integers(0, 2, n).astype(float)
    weights = rng.dirichlet(np.ones(3), n)
    weights /= weights.sum(axis=1, keepdims=True)
    return Cases(np.column_stack([kin, direction]), rng.uniform(-1.2, 1.2, n), weights)


def brute_losses(brute: BruteForce, cases: Cases) -> np.ndarray:
    """The brute-force optimum's loss per case."""
    return np.array([
        brute.optimum(cases.current[i], cases.target[i], Weights(*cases.weights[i]))[1]
        for i in range(len(cases.target))
    ])


def search_losses(selector: Selector, cases: Cases, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(loss, evaluations) per case, each case searched alone as the vehicle would."""
    out = [selector.select(cases.current[i], cases.target[i], Weights(*cases.weights[i]), seed + i)
           for i in range(len(cases.target))]
    return np.array([r.loss for r in out]), np.array([r.evaluations for r in out])


@dataclass(frozen=True)
class QualityReport:
    """Distribution of L_search / L_brute: share within tolerance and quantiles."""

    algorithm: str
    cases: int
    share_within: float
    ratio_p50: float
    ratio_p95: float
    ratio_max: float
    share_better_than_grid: float

    def line(self) -> str:
        """One printable line."""
        return (f"{self.algorithm:13s} cases {self.cases:4d}  within 1 %: {100 * self.share_within:5.1f} %  "
                f"ratio p50 {self.ratio_p50:.4f} p95 {self.ratio_p95:.4f} max {self.ratio_max:.4f}  "
                f"below grid optimum: {100 * self.share_better_than_grid:4.1f} %")


def quality(algorithm: str, search: np.ndarray, brute: np.ndarray) -> QualityReport:
    """Summarise search losses against brute-force losses (same cases)."""
    ratio = search / np.maximum(brute, 1e-12)
    within = search <= (1.0 + QUALITY_TOLERANCE) * brute + 1e-12
    return QualityReport(algorithm, len(search), float(np.mean(within)), float(np.median(ratio)),
                         float(np.quantile(ratio, 0.95)), float(ratio.max()), float(np.mean(search < brute)))
