"""The ask/tell hook of adaptive campaigns: the Planner protocol, the planned-steps iterator the runner runs, the
planner records of the journal, and the deterministic replay that `finbench resume` re-derives the planner from.

A planner proposes the next gait (ask), is told what the gait gave (tell), and can be rebuilt from the journal
(restore). It lives above bench (analysis.planner: it needs the extraction and a surrogate model), so bench names the
strategies by module path and imports them by name, as bench/cli.py loads analysis commands; bench never imports
analysis (tests/test_layers.py). Journal records (`type: "plan"`, docs/campaign.md "Adaptive campaigns"):

- `decision`: `order` (1, 2, ... in measuring order), `gait_id`, `index`, `phase` (`seed` design / `acquire` /
  `random`), `acquisition` (the acquisition value), `predicted` (the surrogate's mean and 90 % interval for thrust
  and power), `estimate` (the estimated model error then), `plan_s` (the planner's wall seconds) and `state` (the
  planner state the next decision starts from: the surrogate's hyperparameters);
- `measured`: `order`, `gait_id`, `index`, `values` (thrust and power means and five-cycle standard errors) or
  `failed` with the reason;
- `stop`: `rule` (`budget_gaits`, `budget_hours`, `target_error`, `candidates`), `detail`, `measured`.

Resume: the planner's measurements come from the `measured` records (float values round-trip exactly through JSON)
and its state from the last `decision`, so the next decision is the one an uninterrupted run makes; a decided gait
that was not finished (killed, halted) is run again first, with no new decision.
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from bench import journal as jn
from bench.campaign import Campaign, GaitStep

#: strategy -> "module:class" of its planner (imported by name: the planners live in the analysis layer)
STRATEGIES: dict[str, str] = {
    "adaptive": "analysis.planner.strategy:AdaptivePlanner",
    "random": "analysis.planner.strategy:RandomPlanner",
}
STOP_RULES = ("budget_gaits", "budget_hours", "target_error", "candidates")


@dataclass
class Decision:
    """The planner's choice of the next gait and why (journaled before the gait runs)."""

    step: GaitStep
    phase: str  #: seed | acquire | random
    acquisition: float = math.nan
    predicted: dict[str, float] = field(default_factory=dict)  #: thrust/power mean, lo90, hi90
    estimate: dict[str, float] = field(default_factory=dict)  #: the estimated model error at this point
    state: dict[str, Any] = field(default_factory=dict)  #: planner state after the decision (restored on resume)
    plan_s: float = 0.0

    def record(self, order: int) -> dict[str, Any]:
        """The journal record of the decision."""
        return {"type": "plan", "event": "decision", "order": order, "gait_id": self.step.gait_id,
                "index": self.step.index, "gait": self.step.gait.to_dict(), "phase": self.phase,
                "acquisition": _finite(self.acquisition), "predicted": self.predicted, "estimate": self.estimate,
                "state": self.state, "plan_s": round(self.plan_s, 4)}


@dataclass
class Stop:
    """Why a planner proposes no more gaits."""

    rule: str  #: one of STOP_RULES
    detail: str
    estimate: dict[str, float] = field(default_factory=dict)  #: the estimated model error at the end


class Planner(Protocol):
    """Chooses gaits one at a time from the campaign's candidates."""

    def ask(self) -> Decision | Stop:
        """The next gait to measure, or why to stop."""
        ...

    def tell(self, step: GaitStep, recording: Path | None, reason: str = "") -> dict[str, Any]:
        """The gait's outcome: its finished recording (None: failed, `reason`). Returns the `measured` record's
        fields (`values`, or `failed`)."""
        ...

    def restore(self, measured: list[dict[str, Any]], last_state: dict[str, Any]) -> None:
        """Rebuild from the journal's `measured` records (in order) and the last decision's `state`."""
        ...


def adaptive(c: Campaign) -> bool:
    """Whether the campaign's gaits are chosen by a planner (strategy adaptive or random)."""
    return c.plan_strategy in STRATEGIES


def budget_gaits(c: Campaign, candidates: int) -> int:
    """The gait budget: plan.budget_gaits, or a quarter of the candidates (rounded up) when it is 0."""
    return min(candidates, c.plan_budget_gaits or math.ceil(candidates / 4))


def candidates(steps: list[GaitStep]) -> list[GaitStep]:
    """The gaits a planner may choose: the table's steps that run (policy `skip` gaits never do)."""
    return [s for s in steps if s.action != "skip"]


def check_plan(c: Campaign, steps: list[GaitStep], device: str | None = None) -> None:
    """Refuse, before anything runs, a planned campaign that can measure nothing: no candidate gait (every gait of
    the table skipped by the attainable-region policy), an adaptive seed design as large as the budget (the planner
    would choose nothing), or an hours budget smaller than its shortest gait.
    CampaignError names the key and the fix."""
    from bench.campaign import CampaignError
    from bench.estimate import duration, estimate

    if not adaptive(c):
        return
    cands = candidates(steps)
    if not cands:
        raise CampaignError(f"plan.strategy = {c.plan_strategy!r}: no candidate gaits (all {len(steps)} of the "
                            "table are skipped by the attainable-region policy); add attainable gaits to the table "
                            "or set [attainable] policy to 'run' or 'clip'")
    budget = budget_gaits(c, len(cands))
    if c.plan_strategy == "adaptive" and c.plan_seed_gaits >= budget:
        raise CampaignError(f"plan.seed_gaits = {c.plan_seed_gaits} is not below the budget of {budget} gaits: the "
                            "whole campaign would be the space-filling seed design and the planner would choose no "
                            "gait; lower plan.seed_gaits or raise plan.budget_gaits")
    if c.plan_budget_hours > 0:
        shortest = min(estimate(c, [s], device).device_s for s in {s.gait.frequency_hz: s for s in cands}.values())
        if c.plan_budget_hours * 3600.0 < shortest:
            raise CampaignError(f"plan.budget_hours = {c.plan_budget_hours:g} h "
                                f"({duration(c.plan_budget_hours * 3600.0)}) is less than one gait (the shortest "
                                f"takes about {duration(shortest)}); raise it, or set 0 for no hours limit")


def finished(state: jn.JournalState) -> bool:
    """Whether a planned campaign has ended (a `stop` record: budget, target error or candidates spent)."""
    return bool(plan_records(state, "stop"))


def load_planner(c: Campaign, steps: list[GaitStep]) -> Planner:
    """The campaign's planner, imported by name (STRATEGIES), over the candidates of `steps`."""
    module, attr = STRATEGIES[c.plan_strategy].split(":")
    cls = getattr(importlib.import_module(module), attr)
    planner: Planner = cls(c, candidates(steps))
    return planner


def plan_records(state: jn.JournalState, event: str | None = None) -> list[dict[str, Any]]:
    """The journal's planner records (of one event), in the order written."""
    return [r for r in state.plans if event is None or r.get("event") == event]


@dataclass
class PlannedSteps:
    """The runner's steps of an adaptive campaign: an iterator that asks the planner after each finished gait.

    `journal` and `state` are the runner's; `idle` runs the planner's work while the device rests (the runner's
    link stays serviced: Runner.idle). Restores the planner from the journal first, so a resumed campaign goes on
    with the sequence an uninterrupted one chooses.
    """

    planner: Planner | None  #: None: made by `make` on first use, inside `idle` (its imports take seconds)
    steps: list[GaitStep]
    journal: jn.Journal
    state: jn.JournalState
    out_dir: Path
    idle: Callable[[Callable[[], Any]], Any] = field(default=lambda work: work())
    make: Callable[[], Planner] | None = None
    stopped: Stop | None = None

    def __post_init__(self) -> None:
        self.by_id = {s.gait_id: s for s in self.steps}

    def todo(self) -> int:
        """Gaits the budget has left (decisions not yet measured included)."""
        return budget_left(self.state)

    @property
    def live(self) -> Planner:
        if self.planner is None:
            assert self.make is not None
            self.planner = self.make()
        return self.planner

    def restore(self) -> GaitStep | None:
        """Rebuild the planner from the journal; the decided gait to (re-)run first, if its gait is not done."""
        decisions = plan_records(self.state, "decision")
        measured = {r["gait_id"]: r for r in plan_records(self.state, "measured")}
        for d in decisions:  # a gait finished before its `measured` record was written (killed between)
            entry = self.state.gaits.get(d["gait_id"])
            if d["gait_id"] not in measured and entry is not None and entry.state == "done":
                measured[d["gait_id"]] = self._measured(d["order"], self.by_id[d["gait_id"]], entry)
        ordered = sorted(measured.values(), key=lambda r: r["order"])
        self.live.restore(ordered, decisions[-1]["state"] if decisions else {})
        if decisions and decisions[-1]["gait_id"] not in measured:
            step = self.by_id[decisions[-1]["gait_id"]]
            if step.gait_id not in self.state.gaits:  # killed between the decision and its gait entry
                self._add_entry(step)
            return step
        return None

    def _add_entry(self, step: GaitStep) -> None:
        entry = jn.GaitEntry(step.index, step.gait_id)
        self.state.gaits[entry.gait_id] = entry
        self.journal.update(entry)

    def _measured(self, order: int, step: GaitStep, entry: jn.GaitEntry) -> dict[str, Any]:
        recording = self.out_dir / entry.file if entry.state == "done" else None
        fields = self.live.tell(step, recording, entry.reason)
        record = {"type": "plan", "event": "measured", "order": order, "gait_id": step.gait_id,
                  "index": step.index, **fields}
        self.journal.append(record)
        self.state.plans.append(record)
        return record

    def __iter__(self) -> Iterator[GaitStep]:
        pending = self.idle(self.restore)  # the device rests meanwhile, its link serviced (Runner.idle)
        order = len(plan_records(self.state, "decision"))
        if pending is not None:
            yield from self._run(pending, order)
        while True:
            t0 = time.perf_counter()
            decision = self.idle(self.live.ask)
            if isinstance(decision, Stop):
                self.stopped = decision
                measured = len(plan_records(self.state, "measured"))
                record = {"type": "plan", "event": "stop", "rule": decision.rule, "detail": decision.detail,
                          "measured": measured, "estimate": decision.estimate}
                self.journal.append(record)
                self.state.plans.append(record)
                return
            decision.plan_s = time.perf_counter() - t0
            order += 1
            record = decision.record(order)
            self.journal.append(record)
            self.state.plans.append(record)
            self._add_entry(decision.step)
            yield from self._run(decision.step, order)

    def _run(self, step: GaitStep, order: int) -> Iterator[GaitStep]:
        """Yield the step to the runner, then tell the planner what it gave (the runner journaled its state)."""
        yield step
        entry = self.state.gaits[step.gait_id]
        if entry.state in ("done", "failed"):
            self.idle(lambda: self._measured(order, step, entry))


def budget_left(state: jn.JournalState) -> int:
    """Gaits the budget has left: the budget less the gaits measured (a failed gait spends none of it; the planner
    excludes it and chooses another)."""
    ok = [m for m in plan_records(state, "measured") if "values" in m]
    return max(0, int(state.header.get("budget_gaits", 0)) - len(ok))


def _finite(x: float) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def status_lines(state: jn.JournalState, directory: Path) -> list[str]:
    """`finbench status` of an adaptive campaign: measured / budget, the estimated model error, the ETA and the
    stop rule when it ended."""
    import datetime as dt

    from bench.campaign import load, plan
    from bench.estimate import duration, estimate

    h = state.header
    budget = int(h.get("budget_gaits", 0))
    measured = plan_records(state, "measured")
    ok = [m for m in measured if "values" in m]
    lines = [f"{h.get('strategy')}: measured {len(ok)}/{budget} (budget) of {h.get('candidates')} candidate gaits"
             + (f", {len(measured) - len(ok)} failed (not counted: the planner chooses others)"
                if len(measured) > len(ok) else "")]
    decisions = plan_records(state, "decision")
    latest = [r for r in state.plans if r.get("event") in ("decision", "stop")]
    est = latest[-1].get("estimate", {}) if latest else {}
    if "loo_rmse_thrust_n" in est:
        lines.append(f"estimated model error (GP leave-one-out RMSE on {est.get('measured')} gaits): thrust "
                     f"{est['loo_rmse_thrust_n']:.4f} N, power {est['loo_rmse_power_w']:.4f} W; GP predictive sd "
                     f"over the attainable gait space: {est['gp_sd_thrust_n']:.4f} N, {est['gp_sd_power_w']:.4f} W")
    stops = plan_records(state, "stop")
    if stops:
        lines.append(f"stopped by {stops[-1]['rule']}: {stops[-1]['detail']}")
        return lines
    left = budget_left(state)
    try:
        c = load(directory / "campaign.toml")
        steps = candidates(plan(c))
        per_gait = estimate(c, steps).device_s / max(len(steps), 1)
    except (OSError, ValueError):
        return lines
    eta = f"ETA: {left} gaits left, about {duration(left * per_gait)} of tank time (bench.estimate, mean gait)"
    times = [state.gaits[d["gait_id"]].time for d in decisions if d["gait_id"] in state.gaits
             and state.gaits[d["gait_id"]].state == "done" and state.gaits[d["gait_id"]].time]
    if len(times) >= 2:
        first, last = (dt.datetime.strptime(t, "%Y-%m-%dT%H:%M:%SZ") for t in (times[0], times[-1]))
        pace = (last - first).total_seconds() / (len(times) - 1)
        if pace > 0:  # journal times have 1 s resolution: gaits faster than that give no pace
            eta += f"; {duration(left * pace)} at this run's measured pace"
    lines.append(eta)
    return lines
