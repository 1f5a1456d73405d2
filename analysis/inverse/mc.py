"""Monte Carlo search, written for latency (as gps.py is): Gaussian clouds around each start's best, one batch per
round, the current gait and its twin scored inside the first batch."""

from __future__ import annotations

import numpy as np

from analysis.inverse.forward import ForwardModel
from analysis.inverse.gps import GpsOutcome, Starts, Table, point_loss
from analysis.inverse.losses import StepSizes
from analysis.inverse.risk import for_search, pessimistic
from analysis.inverse.space import project, sample_feasible


def monte_carlo(model: ForwardModel, table: Table | None, current: np.ndarray, target: np.ndarray,
                weights: np.ndarray, steps: StepSizes, objective: str, table_starts: int,
                rng: np.random.Generator, n_global: int, n_local: int, rounds: int, radius: float,
                shrink: float) -> GpsOutcome:
    """Random search for B decisions (current (B, 5) already feasible) from the current gait, its twin and the
    table picks: `n_global` uniform feasible samples per start (0: the table picks replace them), then `rounds`
    clouds of `n_local` Gaussian samples around each start's best, the radius (step-size units) shrinking by
    `shrink` each round. One model call per phase; draws come from `rng` in a fixed order (seeded by the caller)."""
    pts = Starts.build(table, current, target, weights, steps, objective, table_starts)
    pts.desc = None  # its moves do not carry the descriptions along: the pick is described by one more call
    kin, direction, loss, thrust, power, const = pts.kin, pts.direction, pts.loss, pts.thrust, pts.power, pts.const
    n_pts = len(loss)
    unscored = pts.unscored()  # the current gaits and twins: scored in the first batch
    scale = steps.as_array()
    evaluations = calls = 0
    r = radius
    for phase in range(rounds + (1 if n_global else 0)):
        if phase == 0 and n_global:
            cand = sample_feasible(rng, n_pts * n_global).reshape(n_pts, n_global, 4)
        else:
            cand = project(kin[:, None, :] + rng.standard_normal((n_pts, n_local, 4)) * r * scale)
            r *= shrink
        n_u, n = len(unscored), cand.shape[1]
        gaits = np.empty((n_u + n_pts * n, 5))
        gaits[:n_u, :4] = kin[unscored]
        gaits[:n_u, 4] = direction[unscored]
        gaits[n_u:, :4] = cand.reshape(-1, 4)
        gaits[n_u:, 4] = np.repeat(direction, n)
        t_all, p_all, pen_all = for_search(model, gaits)
        calls += 1
        evaluations += len(gaits)
        if n_u:
            pts.set_predictions(unscored, objective, t_all[:n_u], p_all[:n_u], pen_all[:n_u])
            unscored = unscored[:0]
        t_c = pessimistic(t_all[n_u:].reshape(n_pts, n), pen_all[n_u:].reshape(n_pts, n), const[:, 8:9])
        p_c = p_all[n_u:].reshape(n_pts, n)
        lc = point_loss(objective, const[:, None, :], cand, t_c, p_c)
        best = np.argmin(lc, axis=1)
        rows = np.arange(n_pts)
        bl = lc[rows, best]
        better = np.flatnonzero(bl < loss)
        wb = best[better]
        kin[better], loss[better] = cand[better, wb], bl[better]
        thrust[better], power[better] = t_c[better, wb], p_c[better, wb]
    if len(unscored):  # no phase ran (rounds 0, no global samples): score the starts
        calls, evaluations = calls + 1, evaluations + pts.score(model, objective, unscored)
    return pts.best(evaluations, calls)
