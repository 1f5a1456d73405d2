"""Hooke-Jeeves with its exploratory move evaluated as one stencil batch, written for latency (as gps.py is).

The exploratory move of Hooke & Jeeves (1961) goes coordinate by coordinate: try +e_j and -e_j from the point
reached so far, keep the better if it improves. Every point that walk could visit lies on the 3^n stencil
{-1, 0, +1}^n around its start, so one batch scores all 81 (projected in the walk's order: `project_stencil`) and
the walk is replayed on those losses: the same gaits as `algorithms.hooke_jeeves(exploration='sequential')`, in
one model call per iteration instead of n + 1 (3^n / 2n = 10x the evaluations). The stencil's centre is in the
batch, so a pattern point is scored without a call of its own. Worth it where a call's
fixed cost dominates (the DNN: ~0.1 ms per call, ~1 us per gait); the LSTM, whose cost grows with the batch, keeps
the sequential form (`SearchConfig.hj_exploration`).
"""

from __future__ import annotations

import numpy as np

from analysis.inverse.forward import ForwardModel
from analysis.inverse.gps import GpsOutcome, Starts, Table, dropped_starts, point_loss
from analysis.inverse.losses import StepSizes
from analysis.inverse.risk import for_search, pessimistic
from analysis.inverse.space import project, project_stencil

#: the 3^4 stencil: offsets in {-1, 0, +1} per coordinate; row index sum((o_j + 1) 3^j), so +-e_j is +-3^j away
STENCIL = np.array(np.meshgrid(*[[-1.0, 0.0, 1.0]] * 4, indexing="ij")).reshape(4, -1).T[:, ::-1].copy()
CENTRE = 40
#: the walk's three options per coordinate j, as row offsets in the stencil: stay, +e_j, -e_j
_WALK = [np.array([0, 3 ** j, -(3 ** j)]) for j in range(4)]


def hooke_jeeves_stencil(model: ForwardModel, table: Table | None, current: np.ndarray, target: np.ndarray,
                         weights: np.ndarray, steps: StepSizes, objective: str, table_starts: int,
                         mesh_init: float, mesh_min: float, iterations: int, prune: float,
                         keep: int = 4) -> GpsOutcome:
    """Hooke-Jeeves for B decisions (current (B, 5) already feasible) from the current gait, its twin and the
    table picks (none without a table), with the rules of `algorithms.hooke_jeeves`: the current gaits and twins
    are scored (one small call); starts more than `prune` (relative) worse than their decision's best, and all
    but the `keep` best, are dropped; then each iteration explores every remaining point (one stencil call); the
    mesh halves when an exploration around the base fails, a failed pattern point retreats to its base, and the
    last iteration makes no pattern move."""
    pts = Starts.build(table, current, target, weights, steps, objective, table_starts)
    pts.desc = None  # its moves do not carry the descriptions along: the pick is described by one more call
    kin, direction, loss, thrust, power, const = pts.kin, pts.direction, pts.loss, pts.thrust, pts.power, pts.const
    bsz, k, n_pts = len(target), pts.k, len(pts.loss)
    calls, evaluations = 1, pts.score(model, objective, pts.unscored())  # the current gaits and twins
    mesh = np.full(n_pts, float(mesh_init))
    mesh[dropped_starts(loss.reshape(bsz, k), prune, keep).ravel()] = 0.0
    scale = steps.as_array()
    ns = len(STENCIL)  # 81
    base_kin, base_loss, base_thrust, base_power = kin.copy(), loss.copy(), thrust.copy(), power.copy()
    from_pattern = np.zeros(n_pts, bool)
    for it in range(iterations):
        active = np.flatnonzero(mesh >= mesh_min)
        if len(active) == 0:
            break
        n_a = len(active)
        cand = project_stencil(kin[active], mesh[active, None] * scale)  # (A, 81, 4)
        gaits = np.empty((n_a * ns, 5))
        gaits[:, :4] = cand.reshape(-1, 4)
        gaits[:, 4] = np.repeat(direction[active], ns)
        t_all, p_all, pen_all = for_search(model, gaits)
        calls += 1
        evaluations += len(gaits)
        t_c = pessimistic(t_all.reshape(n_a, ns), pen_all.reshape(n_a, ns), const[active, 8:9])
        p_c = p_all.reshape(n_a, ns)
        lc = point_loss(objective, const[active][:, None, :], cand, t_c, p_c)
        # a centre that is its base keeps the base's loss (as the sequential walk compares against it), so a
        # model whose last bits depend on the batch cannot make staying put look like a success
        at_base = ~from_pattern[active]
        lc[at_base, CENTRE] = base_loss[active[at_base]]
        rows = np.arange(n_a)
        idx = np.full(n_a, CENTRE)
        for moves in _WALK:  # the sequential walk, coordinate j: stay, +e_j, -e_j; the first minimum wins, so
            # +e_j must beat the point strictly and wins a tie with -e_j (as the sequential poll decides)
            options = idx[:, None] + moves
            idx = options[rows, np.argmin(lc[rows[:, None], options], axis=1)]
        cur = lc[rows, idx]
        kin[active], loss[active] = cand[rows, idx], cur
        thrust[active], power[active] = t_c[rows, idx], p_c[rows, idx]
        ok = cur < base_loss[active]
        success, failed = active[ok], active[~ok]
        retreat = failed[from_pattern[failed]]
        mesh[failed[~from_pattern[failed]]] *= 0.5
        kin[retreat], loss[retreat], thrust[retreat], power[retreat] = (
            base_kin[retreat], base_loss[retreat], base_thrust[retreat], base_power[retreat])
        from_pattern[:] = False
        if len(success):
            step = kin[success] - base_kin[success]
            base_kin[success], base_loss[success] = kin[success], loss[success]
            base_thrust[success], base_power[success] = thrust[success], power[success]
            if it < iterations - 1:  # the pattern point: the next stencil's centre scores it
                from_pattern[success] = True
                kin[success] = project(kin[success] + step)
    return pts.best(evaluations, calls)
