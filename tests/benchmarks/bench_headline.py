"""Prints the headline table, (0.8, 0, 0.2) vs (1, 0, 0) per material, model only and measured on sim://MATERIAL,
and runs a long closed loop against sim:// with its measured thrust losses beside the predicted ones.

    python tests/benchmarks/bench_headline.py MODELS [--materials rigid,pdms-1-10,pdms-1-20] [--requests 210]
        [--set normal] [--loop-cycles 1000] [--family dnn] [--seed 2025]

MODELS: a directory from `finbench train DATASET --family dnn -o MODELS` (a dataset made on the simulated bench:
tests/analysis/sim_campaign.py, then `finbench extract`). Not a timed test: it prints figures.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from analysis.closed_loop.controller import ControllerGains, Mission
from analysis.closed_loop.device_plant import DevicePlant
from analysis.closed_loop.loop import run_closed_loop, summary
from analysis.headline import HEADLINE_WEIGHTS, compare, fly
from analysis.inverse.forward import load_forward_model, reachable_thrust
from analysis.inverse.losses import Weights
from analysis.inverse.search import Selector
from analysis.sweep import request_set


def _table(rows: dict[str, dict[str, float | None]]) -> None:
    print("| material | source | L_T (1,0,0) N | L_T (0.8,0,0.2) N | thrust loss added N | P (1,0,0) W | "
          "P (0.8,0,0.2) W | power saved |")
    print("|---|---|---|---|---|---|---|---|")
    for mat, h in rows.items():
        for src in ("predicted", "measured"):
            if h.get(f"{src}_power_saved_w") is None:
                continue
            print(f"| {mat} | {'model' if src == 'predicted' else 'bench (sim://)'} "
                  f"| {h[f'{src}_loss_thrust_at_1_0_0_n']:.3f} | {h[f'{src}_loss_thrust_at_08_0_02_n']:.3f} "
                  f"| {h[f'{src}_thrust_loss_added_n']:+.3f} | {h[f'{src}_power_at_1_0_0_w']:.2f} "
                  f"| {h[f'{src}_power_at_08_0_02_w']:.2f} | {h[f'{src}_power_saved_w']:.2f} W "
                  f"({h[f'{src}_power_saved_pct']:.0f} %) |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("models")
    ap.add_argument("--materials", default="rigid,pdms-1-10,pdms-1-20")
    ap.add_argument("--family", default="dnn")
    ap.add_argument("--set", dest="request_set", default="normal", choices=("normal", "random"))
    ap.add_argument("--requests", type=int, default=210, help="requests drawn per weight (first 10 dropped)")
    ap.add_argument("--seed", type=int, default=2025)
    ap.add_argument("--loop-cycles", type=int, default=1000)
    ap.add_argument("--loop-material", default="pdms-1-10")
    ap.add_argument("--loop-mission", default="position:0:0,150:4,300:4,450:0")
    a = ap.parse_args()
    requests = request_set(a.request_set, a.seed, a.requests)
    rows = {}
    for mat in a.materials.split(","):
        sel = Selector(load_forward_model(a.models, mat, a.family), "gps")
        t0 = time.perf_counter()
        flights, nacks, holds = [], 0, 0
        for i, w in enumerate(HEADLINE_WEIGHTS):  # one fin-sim at a time: an idle one would trip its watchdog
            with DevicePlant.open(f"sim://{mat}?seed={i + 1}") as plant:
                flights.append(fly(sel, requests, w, plant, a.seed))
            nacks += plant.nacks
            holds += sum(c.hold_cycles for c in plant.cycles)
        rows[mat] = compare(*flights)
        print(f"{mat}: {2 * len(requests)} measured cycles ({holds} hold cycles, {nacks} NACKs) in "
              f"{time.perf_counter() - t0:.1f} s", flush=True)
    print(f"\nheadline, {a.request_set} request set, seed {a.seed}, {a.requests - 10} requests after the first 10, "
          f"selector GPS on the {a.family} forward models\n")
    _table(rows)

    if a.loop_cycles:
        sel = Selector(load_forward_model(a.models, a.loop_material, a.family), "gps")
        lo, hi = reachable_thrust(sel.model)
        mission = Mission.parse(a.loop_mission)
        t0 = time.perf_counter()
        with DevicePlant.open(f"sim://{a.loop_material}?seed=3") as plant:
            recs = run_closed_loop(mission, sel, plant, Weights(0.8, 0.0, 0.2), a.loop_cycles,
                                   gains=ControllerGains(max_thrust_n=hi, min_thrust_n=lo), seed=a.seed)
            cycles = list(plant.cycles)
        wall = time.perf_counter() - t0
        s = summary(recs, mission)
        truth = np.array([c.truth_thrust_n for c in cycles], float)
        meas = np.array([r.measured_thrust_n for r in recs])
        pred = np.array([r.predicted_thrust_n for r in recs])
        print(f"\nclosed loop, {a.loop_cycles} cycles on sim://{a.loop_material}, mission {a.loop_mission}, "
              f"weights (0.8, 0, 0.2): {wall:.1f} s wall, {s['duration_s']:.0f} s vehicle time, "
              f"device cycles {cycles[0].device_cycle}..{cycles[-1].device_cycle}, NACKs {plant.nacks}")
        print(f"mean L_T predicted {s['mean_predicted_loss_thrust_n']:.4f} N, measured "
              f"{s['mean_measured_loss_thrust_n']:.4f} N; mean P predicted {s['mean_predicted_power_w']:.3f} W, "
              f"measured {s['mean_measured_power_w']:.3f} W; final reference error {s['final_reference_error']:+.3f}")
        print(f"model error T_pred - T_meas: mean {np.mean(pred - meas):+.4f} N, rms "
              f"{np.sqrt(np.mean((pred - meas) ** 2)):.4f} N; load cell vs SIM_TRUTH: mean "
              f"{np.mean(meas - truth):+.4f} N, rms {np.sqrt(np.mean((meas - truth) ** 2)):.4f} N")


if __name__ == "__main__":
    main()
