"""The adaptive and random planners of bench.planner: a space-filling seed design, then the gait that most reduces
the Gaussian-process surrogates' integrated posterior variance (thrust and power, standardised) over the attainable
gait space (a seeded uniform sample of Eq. 1's region in the candidates' box: the continuous space the inverse search
works in, not only the table's points); stopping on the gait budget, the estimated tank hours, or the estimated
model error.

Every choice is a deterministic function of the campaign (seed, candidates), the measurements in order and the
hyperparameters journaled with the previous decision (bench.planner: resume re-derives the same sequence).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from analysis.planner.gp import GP
from analysis.planner.measure import measure
from bench.campaign import Campaign, GaitStep
from bench.estimate import estimate
from bench.planner import Decision, Stop, budget_gaits
from domain.attainable import attainable

OUTPUTS = ("thrust_n", "power_w")
Z90 = 1.6448536269514722  #: the 90 % two-sided normal quantile
REFIT_ALWAYS_BELOW = 50  #: hyperparameters are re-fitted at every step below this many measurements ...
REFIT_EVERY = 5  #: ... and at every REFIT_EVERY-th step above (the posterior is updated at every step)
MAX_INTEGRATION = 2048  #: integration points: as many as the candidates, at most this many
MAX_SCORED = 8192  #: candidates scored by variance reduction (the highest posterior variance ones beyond this)


def gait_matrix(steps: list[GaitStep]) -> tuple[np.ndarray, np.ndarray]:
    """(frequency, stroke, pitch, offset) of each step's commanded gait, and its direction (0 / 1)."""
    g = np.array([[s.gait.frequency_hz, s.gait.stroke_amplitude_deg, s.gait.pitch_amplitude_deg,
                   s.gait.stroke_pitch_offset_deg] for s in steps], float)
    return g, np.array([int(s.gait.direction) for s in steps], int)


def integration_points(g: np.ndarray, d: np.ndarray, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """n gaits drawn uniformly from the attainable part (Eq. 1) of the box the candidate gaits g (frequency, stroke,
    pitch, offset) span, normalised as the candidates, with the candidates' directions in turn; seeded (PCG64 of
    [seed, 1]: the same points on resume). Empty if the box holds no attainable volume."""
    lo, hi = g.min(0), g.max(0)
    span = np.where(hi > lo, hi - lo, 1.0)
    rng = np.random.Generator(np.random.PCG64([seed, 1]))
    parts, found = [], 0
    for _ in range(200):  # rejection sampling; Eq. 1 keeps about half of the paper's box
        u = lo + rng.random((max(n, 1), 4)) * (hi - lo)
        u = u[attainable(u[:, 0], u[:, 1], u[:, 2])]
        parts.append(u)
        found += len(u)
        if found >= n:
            break
    pts = np.concatenate(parts)[:n] if found >= n else np.empty((0, 4))
    dirs = np.unique(d)
    return (pts - lo) / span, dirs[np.arange(len(pts)) % len(dirs)]


class Surrogate:
    """What both planners share: the candidates normalised to [0, 1], the measurements, the GP fits and the
    error estimate (leave-one-out RMSE, and the GP's own mean predictive sd over the integration set)."""

    phase = "random"

    def __init__(self, c: Campaign, candidates: list[GaitStep]) -> None:
        self.c, self.cands = c, candidates
        g, self.d = gait_matrix(candidates)
        lo, hi = g.min(0), g.max(0)
        self.x = (g - lo) / np.where(hi > lo, hi - lo, 1.0)
        self.two = len(set(self.d.tolist())) > 1
        self.xi, self.di = integration_points(g, self.d, min(len(candidates), MAX_INTEGRATION), c.plan_seed)
        if not len(self.xi):  # no attainable volume in the box (a degenerate table): its own gaits
            self.xi, self.di = self.x, self.d
        self.pos = {s.gait_id: i for i, s in enumerate(candidates)}
        self.budget = budget_gaits(c, len(candidates))
        first = {s.gait.frequency_hz: s for s in reversed(candidates)}  # the estimate differs by frequency only
        per_f = {f: estimate(c, [s]).device_s for f, s in first.items()}
        self.gait_s = np.array([per_f[s.gait.frequency_hz] for s in candidates])
        self.measured: list[tuple[int, dict[str, float]]] = []
        self.failed: list[int] = []
        self.theta: dict[str, list[float]] = {}

    # -------------------------------------------------------------- tell / restore

    def tell(self, step: GaitStep, recording: Path | None, reason: str = "") -> dict[str, Any]:
        """Learn a finished gait from its recording (None: it failed and is not chosen again)."""
        if recording is None:
            self.failed.append(self.pos[step.gait_id])
            return {"failed": reason or "failed"}
        values = measure(recording)
        self.tell_values(step, values)
        return {"values": values}

    def tell_values(self, step: GaitStep, values: dict[str, float]) -> None:
        """Learn a gait's measured values (thrust_n, thrust_n_se, power_w, power_w_se)."""
        self.measured.append((self.pos[step.gait_id], {k: float(v) for k, v in values.items()}))

    def restore(self, measured: list[dict[str, Any]], last_state: dict[str, Any]) -> None:
        """Rebuild from the journal's `measured` records (in order) and the last decision's state."""
        self.measured, self.failed = [], []
        for r in measured:
            if "values" in r:
                self.measured.append((self.pos[r["gait_id"]], {k: float(v) for k, v in r["values"].items()}))
            else:
                self.failed.append(self.pos[r["gait_id"]])
        self.theta = {k: [float(t) for t in v] for k, v in last_state.get("theta", {}).items()}

    # -------------------------------------------------------------- the surrogate

    @property
    def used(self) -> list[int]:
        return [p for p, _ in self.measured] + self.failed

    def available(self) -> np.ndarray:
        mask = np.ones(len(self.cands), bool)
        mask[self.used] = False
        return np.flatnonzero(mask)

    def fit(self) -> dict[str, GP] | None:
        """The GPs on everything measured (None below two measurements); hyperparameters warm-started."""
        n = len(self.measured)
        if n < 2:
            return None
        idx = [p for p, _ in self.measured]
        optimise = n < REFIT_ALWAYS_BELOW or n % REFIT_EVERY == 0
        gps = {}
        for o in OUTPUTS:
            y = np.array([v[o] for _, v in self.measured])
            se = np.array([v[f"{o}_se"] for _, v in self.measured])
            theta = np.array(self.theta[o]) if o in self.theta else None
            gps[o] = GP(theta, self.two).fit(self.x[idx], self.d[idx], y, se, optimise=optimise)
            self.theta[o] = [float(t) for t in gps[o].theta]
        return gps

    def noise(self, gp: GP, o: str) -> float:
        """A new measurement's noise variance (physical units): the median measured one plus the nugget."""
        se = np.median([v[f"{o}_se"] for _, v in self.measured])
        return float(se * se + gp.nugget * gp.sd ** 2)

    def error_estimate(self, gps: dict[str, GP] | None) -> dict[str, float]:
        """Leave-one-out RMSE of the GP on the measured gaits (the stopping rule's estimate), and its mean
        predictive sd over the integration set."""
        if gps is None:
            return {}
        out: dict[str, float] = {}
        for o, gp in gps.items():
            unit = o.split("_")[-1]
            out[f"loo_rmse_{o.split('_')[0]}_{unit}"] = float(np.sqrt(np.mean(gp.loo_residuals() ** 2)))
            _, var = gp.predict(self.xi, self.di)
            out[f"gp_sd_{o.split('_')[0]}_{unit}"] = float(np.sqrt(var.mean()))
        return out

    def predicted(self, gps: dict[str, GP] | None, pos: int) -> dict[str, float]:
        """The surrogates' mean and 90 % interval of the gait's measured value (posterior + noise)."""
        if gps is None:
            return {}
        out: dict[str, float] = {}
        for o, gp in gps.items():
            mean, var = gp.predict(self.x[[pos]], self.d[[pos]])
            half = Z90 * math.sqrt(float(var[0]) + self.noise(gp, o))
            out.update({o: float(mean[0]), f"{o}_lo90": float(mean[0] - half), f"{o}_hi90": float(mean[0] + half)})
        return out

    # -------------------------------------------------------------- asking

    def stop(self, est: dict[str, float]) -> Stop | None:
        """The stopping rules that do not depend on the next gait."""
        c = self.c
        if len(self.measured) >= self.budget:  # failed gaits do not spend it: the planner chooses others instead
            return Stop("budget_gaits", f"{len(self.measured)} of the budget's {self.budget} gaits measured"
                        + (f" ({len(self.failed)} failed, not counted)" if self.failed else ""))
        if not len(self.available()):
            return Stop("candidates", "every candidate gait is measured")
        targets = {"loo_rmse_thrust_n": c.plan_target_thrust_n, "loo_rmse_power_w": c.plan_target_power_w}
        targets = {k: v for k, v in targets.items() if v > 0}
        if targets and est and len(self.measured) >= c.plan_seed_gaits and all(
                est[k] <= v for k, v in targets.items()):
            return Stop("target_error", "estimated error (GP leave-one-out RMSE) within the target: " + ", ".join(
                f"{k} {est[k]:.4g} <= {v:g}" for k, v in targets.items()))
        return None

    def hours_left(self, pos: int) -> Stop | None:
        """budget_hours: stop before a gait whose estimated tank time would exceed it."""
        limit = self.c.plan_budget_hours * 3600.0
        spent = float(self.gait_s[self.used].sum())
        if limit > 0 and spent + self.gait_s[pos] > limit:
            return Stop("budget_hours", f"estimated tank time {spent / 3600:.2f} h spent; the next gait would pass "
                                        f"the budget of {self.c.plan_budget_hours:g} h")
        return None

    def choose(self, gps: dict[str, GP] | None, avail: np.ndarray) -> tuple[int, str, float]:
        raise NotImplementedError

    def ask(self) -> Decision | Stop:
        """The next gait, or why to stop (bench.planner.Planner)."""
        gps = self.fit()
        est = self.error_estimate(gps)
        est["measured"] = len(self.measured)
        stop = self.stop(est)
        if stop is None:
            pos, phase, acquisition = self.choose(gps, self.available())
            stop = self.hours_left(pos)
        if stop is not None:
            stop.estimate = est
            return stop
        return Decision(self.cands[pos], phase, acquisition, self.predicted(gps, pos), est,
                        {"theta": {k: list(v) for k, v in self.theta.items()}})


class RandomPlanner(Surrogate):
    """Random sampling: the candidates in a seeded permutation (numpy PCG64, plan.seed)."""

    def __init__(self, c: Campaign, candidates: list[GaitStep]) -> None:
        super().__init__(c, candidates)
        self.order = np.random.Generator(np.random.PCG64(c.plan_seed)).permutation(len(candidates))

    def choose(self, gps: dict[str, GP] | None, avail: np.ndarray) -> tuple[int, str, float]:
        left = set(avail.tolist())
        return next(int(p) for p in self.order if int(p) in left), "random", math.nan


class AdaptivePlanner(Surrogate):
    """A greedy maximin seed design of plan.seed_gaits gaits (its first gait drawn with plan.seed), then the
    candidate of largest integrated variance reduction, summed over thrust and power (standardised)."""

    def seed_point(self) -> int:
        used = self.used
        z = np.column_stack([self.x, self.d])
        if not used:
            return int(np.random.Generator(np.random.PCG64(self.c.plan_seed)).integers(len(self.cands)))
        dist = np.full(len(z), np.inf)
        for u in used:  # one chosen gait at a time: memory O(candidates) for the dense grid too
            dist = np.minimum(dist, ((z - z[u]) ** 2).sum(1))
        dist[used] = -1.0
        return int(np.argmax(dist))

    def acquisition(self, gps: dict[str, GP], avail: np.ndarray) -> np.ndarray:
        """Integrated variance reduction of each available candidate (standardised thrust + power)."""
        xi, di = self.xi, self.di
        score = np.zeros(len(avail))
        for o, gp in gps.items():
            noise = self.noise(gp, o) / gp.sd ** 2
            score += gp.variance_reduction(xi, di, self.x[avail], self.d[avail], noise)
        return score

    def choose(self, gps: dict[str, GP] | None, avail: np.ndarray) -> tuple[int, str, float]:
        if len(self.used) < self.c.plan_seed_gaits or gps is None:
            return self.seed_point(), "seed", math.nan
        scored = avail
        if len(avail) > MAX_SCORED:  # the dense grid: score the most uncertain candidates
            var = np.zeros(len(avail))
            for i in range(0, len(avail), 20_000):  # in chunks: (chunk x measured) kernels
                part = avail[i:i + 20_000]
                var[i:i + len(part)] = sum(gp.predict(self.x[part], self.d[part])[1] / gp.sd ** 2
                                           for gp in gps.values())
            scored = avail[np.sort(np.argsort(-var, kind="stable")[:MAX_SCORED])]
        score = self.acquisition(gps, scored)
        best = int(np.argmax(score))
        return int(scored[best]), "acquire", float(score[best])


def replay(c: Campaign, steps: list[GaitStep], plans: list[dict[str, Any]]) -> list[Decision | Stop]:
    """Re-derive a journal's decisions: a fresh planner asked once per journaled decision and told the journaled
    measurement after each (what an uninterrupted run chooses from the same measurements). The last entry is the
    decision or stop that follows the last measurement."""
    from bench.planner import candidates, load_planner

    planner = load_planner(c, steps)
    assert isinstance(planner, Surrogate)
    by_id = {s.gait_id: s for s in candidates(steps)}
    measured = {r["order"]: r for r in plans if r.get("event") == "measured"}
    out: list[Decision | Stop] = []
    for r in (r for r in plans if r.get("event") == "decision"):
        out.append(planner.ask())
        m = measured.get(r["order"])
        if m is None:
            return out
        if "values" in m:
            planner.tell_values(by_id[m["gait_id"]], m["values"])
        else:
            planner.failed.append(planner.pos[m["gait_id"]])
    out.append(planner.ask())
    return out
