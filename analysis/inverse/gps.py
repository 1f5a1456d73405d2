"""Generalized pattern search (Torczon 1997), written for latency: the table search step and the complete polls of
every start of every decision, one forward-model batch per poll, few numpy operations per poll.

The mesh expands on success and shrinks on failure, as in Torczon's method; unlike `problem.Evaluator` (which
Hooke-Jeeves and Monte Carlo use) it has three changes that cut the model calls and evaluations per decision
(docs/inverse.md, "Latency"): the search step ranks a finer precomputed table and keeps its best point per
direction; the current gait and its twin are scored in the first poll's batch (no separate call); the poll stops
at a coarser mesh (0.05 step units, half a degree of stroke) or after `max_polls` polls.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.inverse.forward import ForwardModel
from analysis.inverse.losses import StepSizes
from analysis.inverse.risk import Guarded, assess, for_search, for_search_described, pessimistic
from analysis.inverse.space import BACKWARD, EDGE_MARGIN_DEG, FORWARD, LOWER, UPPER, coarse_table, make_gaits
from domain.attainable import PITCH_LIMIT, STROKE_LIMIT

#: rows per model call when the table is predicted (the 2 x 32 LSTM over 50 steps needs ~30 MB per 1024 rows)
TABLE_CHUNK = 1024
#: batches of at least this many gaits are de-duplicated before the model call (_predict_unique)
DEDUPE_MIN = 512
#: complete poll set +-e_i (2n = 8 directions), rows
_DIRS = np.concatenate([np.eye(4), -np.eye(4)])


@dataclass(frozen=True)
class Table:
    """The search step's table: gaits (M, 5) in one block per searched direction (forward first), predicted thrust
    and power (M,), and for the ranking, in float32: rows [z (4), |z|^2, 1] (6, M) of the signed scaled kinematics
    z, thrust and power. Thrust is NaN where the model's feasible set excludes the gait (analysis.inverse.risk);
    `penalty` (M,) is the risk term kappa sigma_T added to L_T (zeros without a Risk). `blocks`: the (start, stop)
    rows of each direction's block. A model trained on one direction gets only that direction's block: the
    other's gaits are excluded, so ranking them (half the search step's work) could never give a start."""

    gaits: np.ndarray
    thrust: np.ndarray
    power: np.ndarray
    rank_rows: np.ndarray
    thrust32: np.ndarray
    power32: np.ndarray
    penalty: np.ndarray
    penalty32: np.ndarray
    blocks: tuple[tuple[int, int], ...]
    #: (M, 4) [mean thrust, mean power, sigma_T, sigma_P] of each gait for a Guarded model (None otherwise): a
    #: pick that no poll improves is reported from it without a model call
    desc: np.ndarray | None = None

    @classmethod
    def build(cls, model: ForwardModel, axes: tuple[int, int, int, int], steps: StepSizes,
              directions: tuple[int, ...] = (FORWARD, BACKWARD)) -> Table:
        """Predict the table once (in batches of TABLE_CHUNK: bounds the LSTM's activation memory) for the
        searched `directions` (the model's trained ones)."""
        kin = coarse_table(axes)
        dirs = [d for d in (FORWARD, BACKWARD) if d in set(directions)] or [FORWARD, BACKWARD]
        gaits = np.concatenate([make_gaits(kin, d) for d in dirs])
        blocks = tuple((i * len(kin), (i + 1) * len(kin)) for i in range(len(dirs)))
        parts = [_assess_described(model, gaits[i:i + TABLE_CHUNK]) for i in range(0, len(gaits), TABLE_CHUNK)]
        thrust, power, penalty, excluded = (np.concatenate([part[j] for part in parts]) for j in range(4))
        desc = np.concatenate([part[4] for part in parts]) if parts and parts[0][4] is not None else None
        bad = ~(np.isfinite(thrust) & np.isfinite(power) & np.isfinite(penalty))
        if bad.any():
            g = gaits[np.argmax(bad)]
            raise ValueError(f"the forward model predicts non-finite thrust or power for {int(bad.sum())} of the "
                             f"search table's {len(gaits)} gaits (first: f {g[0]:.3g} Hz, stroke {g[1]:.3g} deg, "
                             f"pitch {g[2]:.3g} deg, offset {g[3]:.3g} deg, direction {int(g[4])}); the model file "
                             f"is broken: retrain it (finbench train) or load another")
        z = _signed_scaled(gaits, steps)
        # C order: the ranking's (B, 6) x (6, M) product runs ~6x slower on the F-ordered vstack (65 vs 10 us)
        rows = np.vstack([z.T, np.einsum("ij,ij->i", z, z)[None], np.ones((1, len(z)))]).astype(np.float32, order="C")
        thrust = np.where(excluded, np.nan, thrust)
        return cls(gaits, thrust, power, rows, thrust.astype(np.float32), power.astype(np.float32), penalty,
                   penalty.astype(np.float32), blocks, desc)

    def rank(self, z0: np.ndarray, target: np.ndarray, weights: np.ndarray, current_dir: np.ndarray,
             steps: StepSizes, objective: str, per_direction: int) -> np.ndarray:
        """Indices (B, per_direction x blocks) of the lowest-loss table gaits of each direction for each decision.

        float32 and |z - z0|^2 = |z|^2 - 2 z.z0 + |z0|^2 as one small matmul: ~10 passes over the table.
        Only the choice of starts depends on this; their losses are recomputed in float64.
        """
        v = np.empty((len(z0), 6), np.float32)
        v[:, :4] = -2.0 * z0
        v[:, 4] = 1.0
        v[:, 5] = np.einsum("ij,ij->i", z0, z0)
        d = v @ self.rank_rows  # |z - z0|^2
        np.maximum(d, 0.0, out=d)
        if steps.direction_switch:
            d += ((steps.direction_switch * (self.gaits[:, 4][None] != current_dir[:, None])) ** 2).astype(np.float32)
        np.sqrt(d, out=d)
        w = weights.astype(np.float32)
        d *= w[:, 1:2]
        # w_T L_T + w_P L_P: when every decision has the same target (the sweep's lockstep batches) L_T is one row
        # and both terms are one (B, 2) x (2, M) product
        shared = bool(np.all(target == target[0]))
        tgt = np.asarray(target[:1] if shared else target, np.float32)[:, None]
        l_t = np.abs(tgt - self.thrust32[None])
        if self.penalty32.any():
            l_t += self.penalty32[None]
        if objective == "eta":
            with np.errstate(divide="ignore", invalid="ignore"):
                l_t = np.where(self.power32 > 0, l_t / self.power32, np.inf).astype(np.float32)
        if shared and objective != "eta":
            d += w[:, [0, 2]] @ np.vstack([l_t, self.power32[None]])
        else:
            l_t *= w[:, 0:1]
            d += l_t
            d += w[:, 2:3] * self.power32[None]
        d[~np.isfinite(d)] = np.inf  # excluded gaits (NaN thrust) and eta's non-positive powers
        if per_direction == 1:
            return np.column_stack([a + np.argmin(d[:, a:b], axis=1) for a, b in self.blocks])
        k = per_direction
        return np.concatenate([a + np.argpartition(d[:, a:b], k - 1, axis=1)[:, :k] for a, b in self.blocks], axis=1)


def _signed_scaled(gaits: np.ndarray, steps: StepSizes) -> np.ndarray:
    """Kinematics in step units with the pitch signed by direction (losses.signed_kinematics / s_i)."""
    z = gaits[:, :4] / steps.as_array()
    z[:, 2] *= 1.0 - 2.0 * gaits[:, 4]
    return z


@dataclass
class GpsOutcome:
    """Best point per decision: kinematics (B, 4), direction, loss, thrust, power (B,); model cost."""

    kin: np.ndarray
    direction: np.ndarray
    loss: np.ndarray
    thrust: np.ndarray
    power: np.ndarray
    evaluations: int
    model_calls: int
    #: (B, 4) [mean thrust, mean power, sigma_T, sigma_P] of each best point (NaN rows: not described in the search)
    desc: np.ndarray | None = None


@dataclass
class Starts:
    """The search points of B decisions, K per decision, flat over (decision, start) (P = B K rows): the current
    gait, its twin, the table picks. Kinematics (P, 4), direction, loss (current gaits and twins +inf: not scored
    yet), thrust, power (P,), and per point constants `const` (P, 13): signed inverse steps (4), the owner's
    scaled current gait z0 (4), target, weights (3), the squared direction-switch term of L_K."""

    kin: np.ndarray
    direction: np.ndarray
    loss: np.ndarray
    thrust: np.ndarray
    power: np.ndarray
    const: np.ndarray
    k: int
    #: (P, 4) each point's [mean thrust, mean power, sigma_T, sigma_P] from its model call (NaN: not described)
    desc: np.ndarray | None = None

    @classmethod
    def build(cls, table: Table | None, current: np.ndarray, target: np.ndarray, weights: np.ndarray,
              steps: StepSizes, objective: str, table_starts: int) -> Starts:
        """Rank the table (the search step, no model call) and lay out the starts of every decision; without a
        table (or with table_starts 0) the starts are the current gait and its twin only."""
        bsz = len(target)
        z0 = _signed_scaled(current, steps)
        k = 2
        if table is not None and table_starts > 0:
            picks = table.rank(z0, target, weights, current[:, 4], steps, objective, table_starts)
            k += picks.shape[1]
        kin = np.empty((bsz, k, 4))
        kin[:, :2] = current[:, None, :4]
        direction = np.empty((bsz, k))
        direction[:, 0] = current[:, 4]
        direction[:, 1] = 1.0 - current[:, 4]
        thrust = np.zeros((bsz, k))
        power = np.zeros((bsz, k))
        if k > 2:
            kin[:, 2:] = table.gaits[picks, :4]  # type: ignore[union-attr]
            direction[:, 2:] = table.gaits[picks, 4]  # type: ignore[union-attr]
            thrust[:, 2:] = pessimistic(table.thrust[picks], table.penalty[picks],  # type: ignore[union-attr]
                                        target[:, None])
            power[:, 2:] = table.power[picks]  # type: ignore[union-attr]
        const = np.empty((bsz, k, 13))
        const[..., 0:4] = 1.0 / steps.as_array()
        const[..., 2] *= np.where(direction == BACKWARD, -1.0, 1.0)
        const[..., 4:8] = z0[:, None]
        const[..., 8] = target[:, None]
        const[..., 9:12] = weights[:, None]
        const[..., 12] = (steps.direction_switch * (direction != current[:, 4:5])) ** 2
        # the table picks' exact (float64) losses; the current gaits and twins are scored in the first batch
        loss = np.full((bsz, k), np.inf)
        loss[:, 2:] = point_loss(objective, const[:, 2:], kin[:, 2:], thrust[:, 2:], power[:, 2:])
        desc = np.full((bsz, k, 4), np.nan)
        if k > 2 and table.desc is not None:  # type: ignore[union-attr]
            desc[:, 2:] = table.desc[picks]  # type: ignore[union-attr]
        flat = (a.reshape(bsz * k, *a.shape[2:]) for a in (kin, direction, loss, thrust, power, const))
        return cls(*flat, k=k, desc=desc.reshape(bsz * k, 4))

    def unscored(self) -> np.ndarray:
        """Rows of the current gaits and twins: not scored by `build` (a search scores them in a model call)."""
        return np.flatnonzero(np.arange(len(self.loss)) % self.k < 2)

    def set_predictions(self, rows: np.ndarray, objective: str, thrust: np.ndarray, power: np.ndarray,
                        penalty: np.ndarray | None = None, desc: np.ndarray | None = None) -> None:
        """The predictions of the points `rows` (with their risk penalty and description) and their Eq. loss1."""
        if desc is not None and self.desc is not None:
            self.desc[rows] = desc
        if penalty is not None:
            thrust = pessimistic(thrust, penalty, self.const[rows, 8])
        self.thrust[rows], self.power[rows] = thrust, power
        self.loss[rows] = point_loss(objective, self.const[rows], self.kin[rows], self.thrust[rows], self.power[rows])

    def score(self, model: ForwardModel, objective: str, rows: np.ndarray) -> int:
        """Predict the points `rows` in a model call of their own; returns the evaluations (len(rows))."""
        t, p, pen = for_search(model, np.column_stack([self.kin[rows], self.direction[rows]]))
        self.set_predictions(rows, objective, t, p, pen)
        return len(rows)

    def best(self, evaluations: int, calls: int) -> GpsOutcome:
        """The lowest-loss point of each decision."""
        bsz = len(self.loss) // self.k
        flat = np.arange(bsz) * self.k + np.argmin(self.loss.reshape(bsz, self.k), axis=1)
        return GpsOutcome(self.kin[flat], self.direction[flat], self.loss[flat], self.thrust[flat],
                          self.power[flat], evaluations, calls, None if self.desc is None else self.desc[flat])


def dropped_starts(loss: np.ndarray, prune: float, keep: int, tol: float = 1e-12) -> np.ndarray:
    """Which points (B, K losses) a search drops: those more than `prune` (relative to |best|, + `tol`: a model's
    negative power can make the best loss negative) worse than their decision's best, and all but the `keep` best
    of each decision (ties: the earlier point)."""
    best = loss.min(axis=1, keepdims=True)
    out = loss > best + prune * np.abs(best) + tol if np.isfinite(prune) else np.zeros(loss.shape, bool)
    if keep < loss.shape[1]:
        rank = np.empty(loss.shape, np.int64)
        np.put_along_axis(rank, np.argsort(loss, axis=1, kind="stable"), np.arange(loss.shape[1])[None], axis=1)
        out |= rank >= keep
    return out


def point_loss(objective: str, const: np.ndarray, kin: np.ndarray, thrust: np.ndarray,
               power: np.ndarray) -> np.ndarray:
    """Eq. loss1 of points (..., 4) with their constants (..., 13) (Starts.const) and predictions (...)."""
    z = kin * const[..., 0:4]
    z -= const[..., 4:8]
    l_k = np.sqrt(np.einsum("...k,...k->...", z, z) + const[..., 12])
    return _loss(objective, const[..., 9], const[..., 10], const[..., 11], const[..., 8], thrust, power, l_k)


def gps(model: ForwardModel, table: Table, current: np.ndarray, target: np.ndarray, weights: np.ndarray,
        steps: StepSizes, objective: str, table_starts: int, mesh_init: float, mesh_min: float, mesh_max: float,
        max_polls: int, prune: float = np.inf, prune_after: int = 2, levels: int = 1,
        poll_current_first: bool = True) -> GpsOutcome:
    """GPS for B decisions (current (B, 5) already feasible, target (B,), weights (B, 3))."""
    bsz = len(target)
    scale = steps.as_array()
    pts = Starts.build(table, current, target, weights, steps, objective, table_starts)
    k = pts.k
    kin, direction, loss, thrust, power, const = pts.kin, pts.direction, pts.loss, pts.thrust, pts.power, pts.const
    mesh = np.full(bsz * k, float(mesh_init))
    unscored = pts.unscored()
    # `levels` mesh sizes polled together (mesh, mesh/2, ...): one batch does the work of that many failed polls
    factor = 0.5 ** np.arange(levels)
    step_dirs = (factor[:, None, None] * (_DIRS * scale)[None]).reshape(-1, 4)
    level_of = np.repeat(factor, len(_DIRS))
    nd = len(step_dirs)
    evaluations = calls = 0
    (s0, s_slope), (p0, p_slope) = STROKE_LIMIT, PITCH_LIMIT  # Eq. 1, inlined in the poll for speed
    s_lim = s0 - EDGE_MARGIN_DEG
    p_lim = p0 - EDGE_MARGIN_DEG
    # the first batch scores the current gaits and twins and polls the table starts; the pruning then decides
    # which points (current gaits included) poll on
    active = np.arange(bsz * k) if poll_current_first else np.flatnonzero(np.arange(bsz * k) % k >= 2)
    # a start in a direction the model was not trained on (a forward-only model's twin) can never be chosen: it is
    # neither scored nor polled (its loss stays +inf)
    directions = getattr(model, "directions", (0, 1))
    if len(set(directions)) < 2:
        trained = direction == float(directions[0])
        active = active[trained[active]]
        unscored = unscored[trained[unscored]]
    for it in range(max_polls):
        if it >= prune_after and np.isfinite(prune) and len(active):
            active = active[~dropped_starts(loss.reshape(bsz, k), prune, k, 1e-9).ravel()[active]]
        if len(active) == 0:
            break
        cand = kin[active][:, None, :] + mesh[active][:, None, None] * step_dirs  # (A, nd, 4)
        np.clip(cand, LOWER, UPPER, out=cand)
        f = cand[..., 0]
        np.minimum(cand[..., 1], s_lim - s_slope * f, out=cand[..., 1])
        np.minimum(cand[..., 2], p_lim - p_slope * f, out=cand[..., 2])
        n_a = len(active)
        n_u = len(unscored)
        gaits = np.empty((n_u + nd * n_a, 5))
        gaits[n_u:, :4] = cand.reshape(-1, 4)
        gaits[n_u:, 4] = np.repeat(direction[active], nd)
        if n_u:
            gaits[:n_u, :4] = kin[unscored]
            gaits[:n_u, 4] = direction[unscored]
        t_all, p_all, pen_all, d_all, n_eval = _predict_unique(model, gaits)
        calls += 1
        evaluations += n_eval
        if n_u:
            pts.set_predictions(unscored, objective, t_all[:n_u], p_all[:n_u], pen_all[:n_u],
                                None if d_all is None else d_all[:n_u])
            unscored = unscored[:0]
        t_c = pessimistic(t_all[n_u:].reshape(n_a, nd), pen_all[n_u:].reshape(n_a, nd), const[active, 8:9])
        p_c = p_all[n_u:].reshape(n_a, nd)
        lc = point_loss(objective, const[active][:, None, :], cand, t_c, p_c)
        best = np.argmin(lc, axis=1)
        r = np.arange(n_a)
        bl = lc[r, best]
        better = bl < loss[active]
        win = active[better]
        wb = best[better]
        kin[win] = cand[better, wb]
        loss[win] = bl[better]
        thrust[win] = t_c[better, wb]
        power[win] = p_c[better, wb]
        if d_all is not None and pts.desc is not None:
            pts.desc[win] = d_all[n_u:].reshape(n_a, nd, 4)[better, wb]
        ma = mesh[active]
        mesh[active] = np.where(better, np.minimum(2.0 * ma * level_of[best], mesh_max), ma * (0.5 ** levels))
        active = active[mesh[active] >= mesh_min]

    return pts.best(evaluations, calls)


def _assess_described(model: ForwardModel, gaits: np.ndarray) -> tuple[np.ndarray, ...]:
    """analysis.inverse.risk.assess and, for a Guarded model, the gaits' description (None otherwise)."""
    if isinstance(model, Guarded):
        return model.assess_described(gaits, describe=True)
    return (*assess(model, gaits), None)


def _predict_unique(model: ForwardModel,
                    gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray | None, int]:
    """Thrust, power, thrust penalty (analysis.inverse.risk.for_search) and description (for_search_described) of
    every gait (N, 5), each distinct gait predicted once when the batch is large.

    In the sweep's lockstep batches many weights poll from the same table start, so about half the candidates
    repeat (measured: 49 % unique over 100 requests x 33 weights); single decisions (< DEDUPE_MIN gaits) skip it,
    and so do models that do not set `dedupe_batches` (for the DNN, ~1 us per gait, np.unique costs what it saves;
    the LSTM, ~27 us per gait, halves its sweep time).
    """
    if len(gaits) < DEDUPE_MIN or not getattr(model, "dedupe_batches", False):
        t, p, pen, desc = for_search_described(model, gaits)
        return t, p, pen, desc, len(gaits)
    key = np.ascontiguousarray(gaits).view(np.dtype((np.void, gaits.dtype.itemsize * gaits.shape[1]))).ravel()
    _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
    t, p, pen, desc = for_search_described(model, gaits[first])
    return t[inverse], p[inverse], pen[inverse], None if desc is None else desc[inverse], len(first)


def _loss(objective: str, w_t, w_k, w_p, target, thrust, power, l_k):  # type: ignore[no-untyped-def]
    """Eq. loss1 (objective 'thrust') or with L_eta in place of L_T ('eta'); non-finite losses are +inf."""
    if objective == "eta":
        with np.errstate(divide="ignore", invalid="ignore"):
            l_t = np.where(power > 0, np.abs(target - thrust) / power, np.inf)
        out = w_t * l_t + w_k * l_k + w_p * power
        return np.where(np.isfinite(out), out, np.inf)
    out = w_t * np.abs(target - thrust)
    out += w_k * l_k
    out += w_p * power
    out[~np.isfinite(out)] = np.inf  # a NaN or infinite prediction never wins a comparison or an argmin
    return out
