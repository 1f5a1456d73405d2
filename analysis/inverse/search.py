"""One interface to the inverse search: Selector.select(current, target, weights) -> the next gait and its losses."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from analysis.fom import efficiency_loss, tip_speed
from analysis.inverse.algorithms import Incumbents, hooke_jeeves
from analysis.inverse.forward import ForwardModel
from analysis.inverse.gps import GpsOutcome, Table, gps
from analysis.inverse.gps import _loss as total_loss
from analysis.inverse.gps import _signed_scaled as _signed_scaled_rows
from analysis.inverse.hj import hooke_jeeves_stencil
from analysis.inverse.losses import DEFAULT_STEPS, StepSizes, Weights, kinematic_loss, thrust_loss
from analysis.inverse.mc import monte_carlo
from analysis.inverse.problem import Evaluator, Problems
from analysis.inverse.risk import (
    Z90,
    Guarded,
    NoFeasibleGait,
    Risk,
    constant_sigma,
    pessimistic,
    predict_sigma,
    trained_directions,
    validity_of,
)
from analysis.inverse.space import make_gaits, project

ALGORITHMS = ("gps", "hooke-jeeves", "monte-carlo")


@dataclass(frozen=True)
class SearchConfig:
    """Algorithm parameters (docs/inverse.md explains each). Mesh sizes are in step-size units (L_K units)."""

    mesh_init: float = 0.25  # Hooke-Jeeves: initial mesh (it only shrinks)
    mesh_min: float = 0.05  # Hooke-Jeeves: stop below this mesh
    mesh_max: float = 4.0  # GPS: largest mesh after expansions
    max_polls: int = 2  # GPS: at most this many polls (model calls) per decision (docs/inverse.md, "Latency")
    table_axes: tuple[int, int, int, int] = (11, 12, 12, 7)  # GPS search-step table: f, stroke, pitch, offset
    table_starts: int = 1  # GPS: best table points per direction taken as starts
    gps_mesh_init: float = 0.25  # GPS: initial mesh (about half the table's spacing)
    gps_mesh_min: float = 0.05  # GPS: stop below this mesh (0.5 deg of stroke, 0.0125 Hz)
    gps_prune: float = 0.05  # GPS: after `gps_prune_after` polls, stop points > 5 % worse than their decision's best
    gps_prune_after: int = 0  # (0: the table starts are pruned before the first poll, from their table losses)
    gps_levels: int = 4  # GPS: mesh sizes m, m/2, m/4, m/8 polled in the same batch (32 candidates per point)
    gps_poll_current_first: bool = False  # GPS: poll the current gait and twin in the first batch (else only score)
    hj_iterations: int = 2  # Hooke-Jeeves: at most this many explorations (docs/inverse.md: 2 vs 3)
    hj_prune: float = 0.05  # Hooke-Jeeves: drop starts > 5 % worse than their decision's best start
    hj_keep: int = 2  # Hooke-Jeeves: explore at most this many starts per decision (the best; bounds the batch)
    hj_table_starts: int = 1  # Hooke-Jeeves: also start from the best table point(s) per direction
    #: Hooke-Jeeves exploratory move: 'stencil' (one call per iteration), 'sequential' (one per coordinate), or
    #: 'auto': stencil unless the model's cost grows with the batch (`dedupe_batches`: TorchForward sets it from
    #: the family's registry row, `batch_cost` in analysis.models.families: the LSTM and CNN)
    hj_exploration: str = "auto"
    mc_global: int = 0  # Monte Carlo: uniform feasible samples per start (0: the table starts replace them)
    mc_local: int = 16
    mc_rounds: int = 3
    mc_radius: float = 0.5
    mc_shrink: float = 0.5
    mc_table_starts: int = 1  # Monte Carlo: also start from the best table point(s) per direction (no model call)


@dataclass(frozen=True)
class BatchResult:
    """B decisions: gaits (B, 5), predicted thrust/power, L_T, L_K, L_P, L, L_eta (tip speed) (B,), and counts."""

    gait: np.ndarray
    thrust_n: np.ndarray
    power_w: np.ndarray
    loss_thrust: np.ndarray
    loss_kinematic: np.ndarray
    loss_power: np.ndarray
    loss: np.ndarray
    loss_eta: np.ndarray
    evaluations: int
    model_calls: int
    thrust_sigma_n: np.ndarray | None = None  #: the model's calibrated sigma (mean +- 1.645 sigma: 90 %), 0 if none
    power_sigma_w: np.ndarray | None = None
    inside: np.ndarray | None = None  #: whether each chosen gait is inside the model's validity domain
    #: (B, 4) [mean thrust, mean power, sigma_T, sigma_P] of each chosen gait from the search's own model calls
    #: (GPS with a Guarded model; NaN rows or None: `_described` makes one more call)
    described: np.ndarray | None = None

    def item(self, i: int, algorithm: str) -> SearchResult:
        """Decision i as a SearchResult (evaluations shared out evenly over the batch)."""
        n = len(self.loss)
        st = 0.0 if self.thrust_sigma_n is None else float(self.thrust_sigma_n[i])
        sp = 0.0 if self.power_sigma_w is None else float(self.power_sigma_w[i])
        return SearchResult(
            self.gait[i].copy(), float(self.thrust_n[i]), float(self.power_w[i]), float(self.loss_thrust[i]),
            float(self.loss_kinematic[i]), float(self.loss_power[i]), float(self.loss[i]), float(self.loss_eta[i]),
            self.evaluations // n, self.model_calls, algorithm, st, sp,
            True if self.inside is None else bool(self.inside[i]),
        )


@dataclass(frozen=True)
class SearchResult:
    """One decision: the next gait (5,), its predicted thrust (N) and power (W), the losses and the cost."""

    gait: np.ndarray
    thrust_n: float
    power_w: float
    loss_thrust: float
    loss_kinematic: float
    loss_power: float
    loss: float
    loss_eta: float
    evaluations: int
    model_calls: int
    algorithm: str
    thrust_sigma_n: float = 0.0  #: calibrated sigma of the predicted thrust (0: the model gives none)
    power_sigma_w: float = 0.0
    inside: bool = True  #: the gait lies inside the model's validity domain (always, for a model without one)

    def interval(self, z: float = Z90) -> tuple[tuple[float, float], tuple[float, float]]:
        """((thrust low, high), (power low, high)) at mean +- z sigma (default: the 90 % interval)."""
        return ((self.thrust_n - z * self.thrust_sigma_n, self.thrust_n + z * self.thrust_sigma_n),
                (self.power_w - z * self.power_sigma_w, self.power_w + z * self.power_sigma_w))


class Selector:
    """The inverse model of one material: forward model + algorithm + step sizes, ready to decide every cycle.

    For GPS the search step ranks a coarse feasible table whose predictions are computed once here (one batch);
    a decision then polls from the best table points, the current gait and its direction twin.
    """

    def __init__(self, model: ForwardModel, algorithm: str = "gps", steps: StepSizes = DEFAULT_STEPS,
                 config: SearchConfig | None = None, objective: str = "thrust", risk: Risk | None = None) -> None:
        if algorithm not in ALGORITHMS:
            raise ValueError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS)}")
        if objective not in ("thrust", "eta"):
            raise ValueError(f"objective must be 'thrust' or 'eta', got {objective!r}")
        self.risk = risk or Risk()
        self.base_model = model
        #: the search's model: bounded by the validity domain and trained directions, risk-weighted, results with
        #: the model's sigma (risk.Guarded); a model with no domain and no sigma, under neutral settings, is searched
        #: as it is
        guarded = (not self.risk.neutral or (self.risk.domain and validity_of(model) is not None)
                   or hasattr(model, "predict_sigma"))
        self.model = Guarded(model, self.risk) if guarded else model
        self.directions = trained_directions(model) if self.risk.domain else (0, 1)
        self.algorithm, self.steps = algorithm, steps
        self.config = config or SearchConfig()
        c = self.config
        if c.hj_exploration not in ("auto", "stencil", "sequential"):
            raise ValueError(f"hj_exploration must be 'auto', 'stencil' or 'sequential', got {c.hj_exploration!r}")
        if algorithm == "gps" and (c.max_polls < 1 or c.gps_levels < 1 or c.table_starts < 1):
            raise ValueError(f"gps needs max_polls, gps_levels and table_starts >= 1 (the first poll scores the "
                             f"current gait), got {c.max_polls}, {c.gps_levels}, {c.table_starts}")
        self.objective = objective
        self._table_starts = {"gps": c.table_starts, "monte-carlo": c.mc_table_starts,
                              "hooke-jeeves": c.hj_table_starts}[algorithm]
        uses_table = self._table_starts > 0
        self.table = Table.build(self.model, self.config.table_axes, steps, self.directions) if uses_table else None

    def select(self, current: np.ndarray, target_n: float, weights: Weights, seed: int = 0) -> SearchResult:
        """The next gait for one decision (seed feeds Monte Carlo only)."""
        res = self.select_batch(np.asarray(current, float)[None], np.array([target_n]), weights.as_array()[None],
                                seed)
        return res.item(0, self.algorithm)

    def select_batch(self, current: np.ndarray, target_n: np.ndarray, weights: np.ndarray,
                     seed: int = 0) -> BatchResult:
        """B independent decisions searched together (their candidates share the model batches).

        `weights` (B, 3) rows must each satisfy Eq. weights1 (validate with Weights first).
        """
        cur = np.atleast_2d(np.asarray(current, float)).copy()
        cur[:, :4] = project(cur[:, :4])
        problems = Problems(cur, np.asarray(target_n, float), np.atleast_2d(weights), self.steps, self.objective)
        if self.algorithm == "gps":
            out = self._gps(problems)
        elif self.algorithm == "hooke-jeeves" and self.hj_exploration == "stencil":
            out = self._hj_stencil(problems)
        elif self.algorithm == "monte-carlo":
            out = self._monte_carlo(problems, np.random.default_rng(seed))
        else:
            ev = Evaluator(self.model, problems)
            inc = self._starts(ev, problems)
            self._hooke_jeeves_sequential(ev, inc)
            out = _finish(problems, inc, ev)
        return out if self.model is self.base_model else self._described(problems, out)

    def _described(self, problems: Problems, out: BatchResult) -> BatchResult:
        """The chosen gaits with the model's own means, sigmas and domain (one more model call), the losses
        reported without the risk terms; a decision that found no feasible gait raises NoFeasibleGait."""
        if not np.all(np.isfinite(out.loss)):
            i = int(np.argmax(~np.isfinite(out.loss)))
            r = self.risk
            limits = [f"trained directions {', '.join('backward' if d else 'forward' for d in self.directions)}"]
            if math.isfinite(r.max_power_w):
                limits.append(f"power upper bound <= {r.max_power_w:g} W")
            if math.isfinite(r.max_spread_n):
                limits.append(f"thrust spread <= {r.max_spread_n:g} N")
            raise NoFeasibleGait(f"no gait inside the model's domain ({'; '.join(limits)}) can serve the request "
                                 f"{problems.target[i]:+.3f} N; relax the limit, or record the gaits it needs "
                                 "(docs/campaign.md)")
        gait = out.gait
        v = validity_of(self.base_model)
        # a search bounded by the domain chose inside it (an excluded gait's loss is +inf)
        inside = (np.ones(len(gait), bool) if v is None or (self.risk.domain and isinstance(self.model, Guarded))
                  else np.asarray(v.inside(gait), bool))
        const = constant_sigma(self.base_model)
        known = out.described is not None and bool(np.all(np.isfinite(out.described)))
        if isinstance(self.model, Guarded) and not self.model.uses_sigma:
            # the search compared the model's own means (no risk term): its results need only the sigmas, which a
            # single model has without a model call
            if const is not None:
                st, sp = np.full(len(gait), const[0]), np.full(len(gait), const[1])
                calls = out.model_calls
            elif known:  # the search's own calls described its picks
                st, sp = out.described[:, 2].copy(), out.described[:, 3].copy()  # type: ignore[index]
                calls = out.model_calls
            else:
                st, sp = predict_sigma(self.base_model, gait)[2:]
                calls = out.model_calls + 1
            return dataclasses.replace(out, thrust_sigma_n=st, power_sigma_w=sp, inside=inside, model_calls=calls)
        if known:
            t, p, st, sp = (out.described[:, j].copy() for j in range(4))  # type: ignore[index]
            calls = out.model_calls
        else:
            t, p, st, sp = predict_sigma(self.base_model, gait)
            calls = out.model_calls + 1
        l_t = thrust_loss(problems.target, t)
        l_k = out.loss_kinematic
        w = np.atleast_2d(problems.weights)
        l_eta = efficiency_loss(problems.target, t, p, tip_speed(gait[:, 1], gait[:, 0]))
        loss = total_loss(self.objective, w[:, 0], w[:, 1], w[:, 2], problems.target, t, p, l_k)
        return BatchResult(gait, t, p, l_t, l_k, p.copy(), loss, l_eta, out.evaluations, calls, st, sp, inside)

    def _gps(self, problems: Problems) -> BatchResult:
        """GPS through the latency-oriented implementation (analysis.inverse.gps)."""
        c = self.config
        out = gps(self.model, self.table, problems.current, problems.target,  # type: ignore[arg-type]
                  np.asarray(problems.weights, float), self.steps, self.objective, c.table_starts, c.gps_mesh_init,
                  c.gps_mesh_min, c.mesh_max, c.max_polls, c.gps_prune, c.gps_prune_after, c.gps_levels,
                  c.gps_poll_current_first)
        return self._outcome(problems, out)

    def _hj_stencil(self, problems: Problems) -> BatchResult:
        """Hooke-Jeeves with the one-batch exploratory move (analysis.inverse.hj)."""
        c = self.config
        out = hooke_jeeves_stencil(self.model, self.table, problems.current, problems.target,
                                   np.asarray(problems.weights, float), self.steps, self.objective,
                                   c.hj_table_starts, c.mesh_init, c.mesh_min, c.hj_iterations, c.hj_prune,
                                   c.hj_keep)
        return self._outcome(problems, out)

    def _monte_carlo(self, problems: Problems, rng: np.random.Generator) -> BatchResult:
        """Monte Carlo (analysis.inverse.mc)."""
        c = self.config
        out = monte_carlo(self.model, self.table, problems.current, problems.target,
                          np.asarray(problems.weights, float), self.steps, self.objective, c.mc_table_starts, rng,
                          c.mc_global, c.mc_local, c.mc_rounds, c.mc_radius, c.mc_shrink)
        return self._outcome(problems, out)

    @staticmethod
    def _outcome(problems: Problems, out: GpsOutcome) -> BatchResult:
        """A BatchResult from the best point per decision of a latency-oriented search."""
        gait = make_gaits(out.kin, out.direction)
        l_eta = efficiency_loss(problems.target, out.thrust, out.power, tip_speed(gait[:, 1], gait[:, 0]))
        return BatchResult(gait, out.thrust, out.power, thrust_loss(problems.target, out.thrust),
                           kinematic_loss(problems.current, gait, problems.steps), out.power.copy(), out.loss, l_eta,
                           out.evaluations, out.model_calls, described=out.desc)

    def _starts(self, ev: Evaluator, problems: Problems) -> Incumbents:
        """K starting points per decision: the current gait, its twin in the other direction, best table points."""
        bsz = problems.size
        kin = np.repeat(problems.current[:, None, :4], 2, axis=1)
        direction = np.stack([problems.current[:, 4], 1.0 - problems.current[:, 4]], axis=1)
        scored = ev(np.repeat(np.arange(bsz), 2), kin.reshape(-1, 4), direction.reshape(-1))
        shape = (bsz, 2)
        inc = Incumbents(kin, direction, scored.loss.reshape(shape), scored.thrust.reshape(shape),
                         scored.power.reshape(shape))
        if self.table is None:
            return inc
        # table starts (mc_table_starts, hj_table_starts): ranked and scored from the table's predictions
        t = self.table
        z0 = _signed_scaled_rows(problems.current, self.steps)
        picks = t.rank(z0, problems.target, np.asarray(problems.weights, float), problems.current[:, 4], self.steps,
                       self.objective, self._table_starts)
        gaits = t.gaits[picks]
        kp = picks.shape[1]
        owner = np.repeat(np.arange(bsz), kp)
        thrust = pessimistic(t.thrust[picks], t.penalty[picks], problems.target[:, None])
        loss = ev.score(owner, gaits.reshape(-1, 5), thrust.ravel(), t.power[picks].ravel()).reshape(bsz, kp)
        return Incumbents(np.concatenate([inc.kin, gaits[..., :4]], axis=1),
                          np.concatenate([inc.direction, gaits[..., 4]], axis=1),
                          np.concatenate([inc.loss, loss], axis=1),
                          np.concatenate([inc.thrust, thrust], axis=1),
                          np.concatenate([inc.power, t.power[picks]], axis=1))

    @property
    def hj_exploration(self) -> str:
        """The Hooke-Jeeves exploration actually used ('auto' resolved for this model)."""
        mode = self.config.hj_exploration
        if mode == "auto":
            return "sequential" if getattr(self.model, "dedupe_batches", False) else "stencil"
        return mode

    def _hooke_jeeves_sequential(self, ev: Evaluator, inc: Incumbents) -> None:
        """Hooke-Jeeves with one batch per exploratory coordinate (analysis.inverse.algorithms)."""
        c = self.config
        hooke_jeeves(ev, inc, self.steps.as_array(), c.mesh_init, c.mesh_min, c.hj_iterations, c.hj_prune,
                     c.hj_keep)


def _finish(problems: Problems, inc: Incumbents, ev: Evaluator) -> BatchResult:
    """Best point per decision and its three losses (L_eta with the tip speed of Eq. fom4)."""
    best = np.argmin(inc.loss, axis=1)
    rows = np.arange(problems.size)
    gait = make_gaits(inc.kin[rows, best], inc.direction[rows, best])
    thrust, power = inc.thrust[rows, best], inc.power[rows, best]
    l_eta = efficiency_loss(problems.target, thrust, power, tip_speed(gait[:, 1], gait[:, 0]))
    return BatchResult(
        gait, thrust, power, thrust_loss(problems.target, thrust), kinematic_loss(problems.current, gait,
                                                                                  problems.steps),
        power.copy(), inc.loss[rows, best], l_eta, ev.gaits, ev.calls,
    )
