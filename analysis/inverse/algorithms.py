"""Hooke-Jeeves with one batch per exploratory coordinate, over the generic evaluator (problem.Evaluator): the
form for models whose cost grows with the batch, and the reference the stencil form (hj.py) is tested against."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.inverse.gps import dropped_starts
from analysis.inverse.problem import Evaluator
from analysis.inverse.space import project


@dataclass
class Incumbents:
    """Search points, K per decision: kinematics (B, K, 4), direction (B, K), loss, thrust, power (B, K)."""

    kin: np.ndarray
    direction: np.ndarray
    loss: np.ndarray
    thrust: np.ndarray
    power: np.ndarray

    def update(self, mask: np.ndarray, kin: np.ndarray, loss: np.ndarray, thrust: np.ndarray,
               power: np.ndarray) -> None:
        """Replace the points where `mask` (B, K) holds; the other arguments are flat over mask's True entries."""
        self.kin[mask] = kin
        self.loss[mask] = loss
        self.thrust[mask] = thrust
        self.power[mask] = power


def coordinate_directions(n: int = 4) -> np.ndarray:
    """The 2n positive spanning set +-e_i, (2n, n)."""
    eye = np.eye(n)
    return np.concatenate([eye, -eye])


def poll(ev: Evaluator, inc: Incumbents, mesh: np.ndarray, active: np.ndarray, dirs: np.ndarray,
         scale: np.ndarray) -> np.ndarray:
    """One complete poll of every active point, all candidates in one batch; returns improved (B, K).

    Candidates are x + mesh * d * s (mesh in step-size units), projected onto the feasible set; the best
    candidate replaces its point when it lowers the loss.
    """
    b_idx, k_idx = np.nonzero(active)
    n_dir = len(dirs)
    base = inc.kin[b_idx, k_idx]
    cand = project(base[:, None, :] + mesh[b_idx, k_idx][:, None, None] * dirs[None] * scale)
    owner = np.repeat(b_idx, n_dir)
    scored = ev(owner, cand.reshape(-1, 4), np.repeat(inc.direction[b_idx, k_idx], n_dir))
    loss = scored.loss.reshape(-1, n_dir)
    best = np.argmin(loss, axis=1)
    rows = np.arange(len(b_idx))
    better = loss[rows, best] < inc.loss[b_idx, k_idx]
    improved = np.zeros_like(active)
    improved[b_idx[better], k_idx[better]] = True
    flat = (rows * n_dir + best)[better]
    inc.update(improved, cand[rows, best][better], loss[rows, best][better], scored.thrust[flat], scored.power[flat])
    return improved


def hooke_jeeves(ev: Evaluator, inc: Incumbents, scale: np.ndarray, mesh_init: float, mesh_min: float,
                 max_iterations: int, prune: float = np.inf, keep: int = 4) -> None:
    """Hooke & Jeeves (1961) from K starts per decision: coordinate-wise exploration, then a pattern move along
    the last success; the mesh halves when an exploration around the base fails.

    Each exploratory coordinate's two candidates (for every active point) are one batch, so an exploration costs
    n model calls and the pattern point one more (`analysis.inverse.hj` does the same walk in one batch).
    Starts whose loss is more than `prune` (relative) above their decision's best start, and all but the `keep`
    best, are dropped first (gps.dropped_starts).
    A pattern move is not made in the last iteration (it would never be explored).
    """
    n = inc.kin.shape[-1]
    mesh = np.full(inc.loss.shape, float(mesh_init))
    base = Incumbents(inc.kin.copy(), inc.direction, inc.loss.copy(), inc.thrust.copy(), inc.power.copy())
    from_pattern = np.zeros(inc.loss.shape, bool)
    mesh[dropped_starts(inc.loss, prune, keep)] = 0.0
    for it in range(max_iterations):
        active = mesh >= mesh_min
        if not active.any():
            break
        for i in range(n):  # exploration around inc (the pattern point or the base)
            poll(ev, inc, mesh, active, coordinate_directions(n)[[i, n + i]], scale)
        success = active & (inc.loss < base.loss)
        retreat = active & ~success & from_pattern
        shrink = active & ~success & ~from_pattern
        mesh[shrink] *= 0.5
        _restore(inc, base, retreat)
        from_pattern = np.zeros_like(success)
        if success.any():
            step = inc.kin[success] - base.kin[success]
            base.update(success, inc.kin[success], inc.loss[success], inc.thrust[success], inc.power[success])
            if it < max_iterations - 1:
                from_pattern = success
                _pattern_move(ev, inc, success, inc.kin[success] + step)


def _restore(inc: Incumbents, base: Incumbents, mask: np.ndarray) -> None:
    """Move the points in `mask` back to their base."""
    inc.update(mask, base.kin[mask], base.loss[mask], base.thrust[mask], base.power[mask])


def _pattern_move(ev: Evaluator, inc: Incumbents, mask: np.ndarray, target_kin: np.ndarray) -> None:
    """Jump the points in `mask` to the (projected) pattern point, scoring it (one batch); HJ accepts it
    unconditionally, the base keeps the best so far."""
    b_idx, k_idx = np.nonzero(mask)
    kin = project(target_kin)
    scored = ev(b_idx, kin, inc.direction[mask])
    inc.update(mask, kin, scored.loss, scored.thrust, scored.power)


__all__ = ["Incumbents", "hooke_jeeves"]
