"""Paired closed loop on the simulated bench: the same 1,000 thrust requests (the sweep's normal set) flown with
kappa = 0 and with risk-weighted kappas, same seed, same device; measured |thrust error| p95 and mean power.

    python tests/benchmarks/bench_risk.py --work /tmp/risk               # builds the models once (cached in WORK)
    python tests/benchmarks/bench_risk.py --work /tmp/risk --cycles 200 --kappas 0,2

Models: a 5-DNN ensemble with calibrated intervals (`finbench train --family dnn --ensemble 5`) trained on a
sim:// campaign of the paper's table with backward twins (1,728 gaits, PDMS 1:10, seed 1), made in WORK if absent.
Each request is one decision; the chosen gait runs on the device (DevicePlant: a hold cycle between loop cycles) for
1 + SETTLE cycles and the last is the measured one (`--settle`, default 1); the chosen gait is the next decision's
current gait. Why settle: the forward models and their intervals describe steady cycles (five-cycle means of held
gaits), while the first cycle after a gait change carries the quarter-cycle blend and the servos' and the fin's
transient from the previous gait, which no steady-cycle model sees; measured here, that transient is most of the
first cycle's error (|measured - predicted| p95 ~0.25 N on the first cycle against ~0.10 N from the second on, with
the ensemble's sigma ~0.026 N). Both are printed: the settled cycle (what kappa can act on) and the first cycle.
Weights default (1, 0, 0): the thrust error is then the model's, not a deliberate thrust-power trade (with
(0.8, 0, 0.2) the search misses the request on purpose by up to ~0.15 N at p95 to save power).
Target (issue 16): p95 falls by >= 30 % at <= 10 % more power.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis.closed_loop.device_plant import DevicePlant  # noqa: E402
from analysis.inverse import Selector, Weights  # noqa: E402
from analysis.inverse.forward import load_forward_model, reachable_thrust  # noqa: E402
from analysis.inverse.risk import Risk  # noqa: E402
from analysis.inverse.threads import decision_threads  # noqa: E402
from analysis.sweep import REQUESTS_DROPPED, REST_GAIT, request_set  # noqa: E402
from domain.tables import PAPER_GRID  # noqa: E402
from tests.analysis.sim_campaign import campaign_text, run_campaign  # noqa: E402

MATERIAL = "pdms-1-10"


def finbench(*args: str) -> None:
    """Run one finbench command; fail with its output."""
    proc = subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    if proc.returncode != 0:
        raise SystemExit(f"finbench {' '.join(args)} failed:\n{proc.stdout[-2000:]}\n{proc.stderr[-2000:]}")


def build(work: Path, family: str, ensemble: int) -> Path:
    """The campaign, dataset and models in WORK (each step skipped when its output exists)."""
    runs, data, models = work / "runs" / MATERIAL, work / "dataset", work / "models"
    if not (runs / "journal.jsonl").exists():
        t0 = time.perf_counter()
        g = PAPER_GRID
        run_campaign(runs, campaign_text(MATERIAL, list(g["stroke_amplitude_deg"]), list(g["pitch_amplitude_deg"]),
                                         list(g["frequency_hz"]), list(g["stroke_pitch_offset_deg"]),
                                         ("forward", "backward"), seed=1, rest_s=0.5))
        print(f"campaign: {time.perf_counter() - t0:.0f} s")
    if not (data / "gaits.parquet").exists():
        finbench("extract", str(runs), "-o", str(data))
    if not models.exists():
        t0 = time.perf_counter()
        finbench("train", str(data), "--family", family, "--ensemble", str(ensemble), "-o", str(models))
        print(f"training: {time.perf_counter() - t0:.0f} s")
    return models


def fly(selector: Selector, requests: np.ndarray, weights: Weights, device: str,
        settle: int = 1) -> dict[str, np.ndarray]:
    """Each request: one decision, its gait run for 1 + `settle` device cycles; the last is measured (thrust,
    power), the first kept beside it (first_thrust, first_power)."""
    keys = ("request", "thrust", "power", "first_thrust", "first_power", "pred", "sigma", "direction")
    out: dict[str, list[float]] = {k: [] for k in keys}
    current = np.array(REST_GAIT)
    with DevicePlant.open(device) as plant:
        for j, target in enumerate(requests):
            res = selector.select(current, float(target), weights, j)
            first = plant.run_cycle(res.gait)
            thrust, power = first
            for _ in range(settle):
                thrust, power = plant.run_cycle(res.gait)
            for k, v in (("request", target), ("thrust", thrust), ("power", power), ("first_thrust", first[0]),
                         ("first_power", first[1]), ("pred", res.thrust_n), ("sigma", res.thrust_sigma_n),
                         ("direction", res.gait[4])):
                out[k].append(float(v))
            current = res.gait
    return {k: np.asarray(v)[REQUESTS_DROPPED:] for k, v in out.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--work", type=Path, required=True, help="campaign, dataset and models are cached here")
    ap.add_argument("--models", type=Path, default=None, help="use these models instead of building them")
    ap.add_argument("--family", default="dnn")
    ap.add_argument("--ensemble", type=int, default=5)
    ap.add_argument("--cycles", type=int, default=1000)
    ap.add_argument("--kappas", default="0,1,2,4", help="kappa = 0 first: the reference")
    ap.add_argument("--weights", default="1,0,0")
    ap.add_argument("--settle", type=int, default=1,
                    help="cycles each chosen gait is held before the measured one (0: measure the first cycle)")
    ap.add_argument("--seed", type=int, default=2025)
    ap.add_argument("--unreachable", action="store_true",
                    help="fly requests past the reachable thrust as drawn (their error is the fin's, not the model's)")
    args = ap.parse_args()
    models = args.models or build(args.work, args.family, args.ensemble)
    decision_threads(1)
    model = load_forward_model(str(models), MATERIAL, args.family)
    decision_threads(1)  # torch is loaded now
    requests = request_set("normal", args.seed, args.cycles + REQUESTS_DROPPED)
    if not args.unreachable:  # as the closed loop's controller does: a request past the reachable thrust is clipped
        lo, hi = reachable_thrust(Selector(model, "gps").model)
        print(f"requests clipped to the reachable {lo:+.3f} .. {hi:+.3f} N "
              f"({int(np.sum((requests < lo) | (requests > hi)))} of {len(requests)})")
        requests = np.clip(requests, lo, hi)
    weights = Weights.parse(args.weights)
    device = f"sim://{MATERIAL}?seed={args.seed}&speed=max"
    print(f"{args.cycles} requests (normal set, seed {args.seed}), weights {args.weights}, each gait held "
          f"{args.settle} cycle(s) before the measured one, {models}")
    print(f"{'kappa':>6} {'|err| p50':>10} {'|err| p95':>10} {'mean P W':>9} {'1st p95':>8} {'1st P W':>8} "
          f"{'pred sigma':>10} {'bwd %':>6} {'s':>5}")
    rows = []
    for kappa in (float(k) for k in args.kappas.split(",")):
        t0 = time.perf_counter()
        r = fly(Selector(model, "gps", risk=Risk(kappa=kappa)), requests, weights, device, args.settle)
        err = np.abs(r["request"] - r["thrust"])
        first = np.abs(r["request"] - r["first_thrust"])
        row = {"kappa": kappa, "p50": float(np.quantile(err, 0.5)), "p95": float(np.quantile(err, 0.95)),
               "power": float(r["power"].mean()), "first_p95": float(np.quantile(first, 0.95)),
               "first_power": float(r["first_power"].mean()), "sigma": float(r["sigma"].mean()),
               "backward_pct": float(100 * r["direction"].mean()), "seconds": time.perf_counter() - t0}
        rows.append(row)
        print(f"{kappa:6.2f} {row['p50']:10.4f} {row['p95']:10.4f} {row['power']:9.3f} {row['first_p95']:8.4f} "
              f"{row['first_power']:8.3f} {row['sigma']:10.4f} {row['backward_pct']:6.1f} {row['seconds']:5.0f}")
    base = rows[0]
    for row in rows[1:]:
        fall = 1 - row["p95"] / base["p95"]
        more = row["power"] / base["power"] - 1
        ok = fall >= 0.30 and more <= 0.10
        fall1 = 1 - row["first_p95"] / base["first_p95"]
        print(f"kappa {row['kappa']:g}: measured cycle p95 {-100 * fall:+.1f} %, mean power {100 * more:+.1f} %  "
              f"({'meets' if ok else 'misses'} the target: p95 -30 % at <= +10 % power); first cycle after the "
              f"change p95 {-100 * fall1:+.1f} %")
    summary = {"settle": args.settle, "weights": args.weights, "rows": rows}
    (args.work / "bench_risk.json").write_text(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
