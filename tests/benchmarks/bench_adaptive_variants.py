"""Acquisition variants of the adaptive planner against bench_adaptive's measured pools (issue 17): prints each
variant's GP thrust and power MAE on the evaluation set at 1/8, 3/16 and 1/4 of the table, per fin and seed.

    python tests/benchmarks/bench_adaptive_variants.py --cache build/bench_adaptive [--fins pdms-1-20]
                                                       [--seeds 0,1] [--variants baseline,table,table+thrust3]

The pools (the measured candidate table and evaluation set of each fin) come from bench_adaptive.py's --cache
(`bench_adaptive.py --pool-only` measures them). Each variant is the shipped AdaptivePlanner with one change of its
acquisition; the sequence is scored with bench_adaptive.gp_score, as bench_adaptive's `gp` family, so the figures
compare with its table (docs/campaign.md, "What was tried for the thrust ratio"). Variants:

- `baseline`: the shipped planner (integrated variance reduction, thrust and power standardised, weight 1 each,
  over a seeded uniform sample of the continuous attainable space: analysis.planner.strategy.integration_points);
- `table`: integrated over the table's attainable candidates instead (the planner before this benchmark);
- `thrust3`: thrust's variance reduction weighted 3x;
- `residual`: integration points weighted by the kernel-smoothed squared leave-one-out residual (where the
  surrogate is wrong, not only where it is unsure);
- `seed16`: a seed design of 16 gaits instead of 24;
- `oracle`: integrated over the evaluation gaits themselves. Not a planner (no strategy may see the evaluation
  set): a bound on what any integrated-variance acquisition can gain on this metric.

Changes combine with `+` (`table+thrust3`: the weighting on the table's integration set). Figures are printed,
never asserted.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core: before numpy loads
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy.linalg import solve_triangular  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_adaptive as ba  # noqa: E402

from analysis.planner import strategy as st  # noqa: E402
from analysis.planner.gp import GP  # noqa: E402
from bench import campaign as cp  # noqa: E402

GAIT = ["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg"]


class Variant(st.AdaptivePlanner):
    """The shipped planner with per-output weights, an integration set of its own and optional residual weights."""

    weights = {"thrust_n": 1.0, "power_w": 1.0}
    residual = False
    points: tuple[np.ndarray, np.ndarray] | None = None  #: (x normalised as the candidates, direction)

    def acquisition(self, gps: dict[str, GP], avail: np.ndarray) -> np.ndarray:
        xi, di = self.points if self.points is not None else (self.xi, self.di)
        score = np.zeros(len(avail))
        for o, gp in gps.items():
            noise = self.noise(gp, o) / gp.sd ** 2
            if not self.residual:
                score += self.weights[o] * gp.variance_reduction(xi, di, self.x[avail], self.d[avail], noise)
                continue
            k_in = gp.kernel(xi, di, gp.x, gp.d)
            local = k_in @ (gp.loo_residuals() / gp.sd) ** 2 / np.maximum(k_in.sum(1), 1e-12)
            a = solve_triangular(gp.chol, k_in.T, lower=True)
            b = solve_triangular(gp.chol, gp.kernel(gp.x, gp.d, self.x[avail], self.d[avail]), lower=True)
            cov = gp.kernel(xi, di, self.x[avail], self.d[avail]) - a.T @ b
            var_c = np.maximum(gp.prior_variance - (b * b).sum(0), 1e-12)
            weight = (local / local.mean())[:, None]
            score += self.weights[o] * ((cov * cov) * weight).sum(0) / (var_c + noise) / len(xi)
        return score


def normalise(planner: st.Surrogate, gaits: np.ndarray) -> np.ndarray:
    """Gaits (n, 4) in the planner's candidate normalisation."""
    g, _ = st.gait_matrix(planner.cands)
    lo, hi = g.min(0), g.max(0)
    return (gaits - lo) / np.where(hi > lo, hi - lo, 1.0)


def sequence(variant: str, c: cp.Campaign, table: pd.DataFrame, evaluation: pd.DataFrame, budget: int,
             seed: int) -> list[int]:
    """The variant planner's choices (table row positions) against the pool."""
    import dataclasses

    from bench.planner import Decision, candidates

    seed_gaits = 16 if "seed16" in variant.split("+") else 24
    c = dataclasses.replace(c, plan_seed=seed, plan_budget_gaits=budget, plan_seed_gaits=seed_gaits)
    steps = candidates(cp.plan(c))
    planner = Variant(c, steps)
    for change in variant.split("+"):  # changes combine: table+thrust3
        if change == "thrust3":
            planner.weights = {"thrust_n": 3.0, "power_w": 1.0}
        elif change == "residual":
            planner.residual = True
        elif change == "table":
            keep = np.flatnonzero([s.gait.attainable for s in steps])
            planner.points = (planner.x[keep], planner.d[keep])
        elif change == "oracle":
            g = evaluation[GAIT + ["direction"]].to_numpy(np.float64)
            planner.points = (normalise(planner, g[:, :4]), g[:, 4].astype(int))
        elif change not in ("baseline", "seed16"):
            raise SystemExit(f"unknown variant {change!r}: baseline, table, thrust3, residual, oracle, seed16 "
                             "(joined by +)")
    values = table.to_dict("records")
    order = []
    while True:
        d = planner.ask()
        if not isinstance(d, Decision):
            return order
        pos = planner.pos[d.step.gait_id]
        planner.tell_values(d.step, {k: values[pos][k] for k in ("thrust_n", "thrust_n_se", "power_w",
                                                                 "power_w_se")})
        order.append(pos)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=ROOT / "build" / "bench_adaptive")
    ap.add_argument("--fins", default=",".join(ba.FINS))
    ap.add_argument("--seeds", default="0,1")
    ap.add_argument("--variants", default="baseline,table,thrust3,residual,oracle")
    ap.add_argument("--table", choices=("twins", "forward"), default="twins")
    args = ap.parse_args()
    twins = args.table == "twins"
    table_part, eval_part = ba.parts(twins)
    grid = {k: list(v) for k, v in cp.PAPER_GRID.items()}
    print(f"{'fin':10} {'variant':15} seed  n    thrust MAE N  power MAE W   (s)", flush=True)
    for fin in args.fins.split(","):
        files = [args.cache / fin / part / "values.json" for part in (table_part, eval_part)]
        if not all(f.exists() for f in files):
            raise SystemExit(f"{fin}: no measured pool under {args.cache / fin}; run `python "
                             f"tests/benchmarks/bench_adaptive.py --pool-only --fins {fin} --cache {args.cache}`")
        table, evaluation = (pd.DataFrame(json.loads(f.read_text())) for f in files)
        c = ba.campaign(fin, grid, "table", twins)
        budget = -(-len(table) // 4)
        for variant in args.variants.split(","):
            for seed in (int(s) for s in args.seeds.split(",")):
                t0 = time.perf_counter()
                order = sequence(variant, c, table, evaluation, budget, seed)
                for n in (budget // 2, budget * 3 // 4, budget):
                    t, p = ba.gp_score(table.iloc[order[:n]], evaluation)
                    print(f"{fin:10} {variant:15} {seed:4d} {n:4d}  {t:.5f}       {p:.5f}     "
                          f"({time.perf_counter() - t0:.0f})", flush=True)


if __name__ == "__main__":
    main()
