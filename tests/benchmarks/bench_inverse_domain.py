"""The inverse search with models that know their limits (issue 16): backward gaits never chosen for forward-only
models, the power ceiling never crossed on the upper bound, and the latency of risk-aware decisions.

    python tests/benchmarks/bench_inverse_domain.py --models MODELS [--material pdms-1-10] [--requests 1000]

MODELS: trained cards (`finbench train ... --family all` and `--family dnn --ensemble 5`). One torch thread and
one BLAS thread (analysis.inverse.threads.decision_threads); latency is wall time with the thread's CPU time beside
it (on a shared machine the wall p99 measures the other jobs). Prints every figure; asserts nothing.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis.inverse import Selector, Weights  # noqa: E402
from analysis.inverse.check import random_cases  # noqa: E402
from analysis.inverse.forward import load_forward_model  # noqa: E402
from analysis.inverse.risk import Z90, Risk  # noqa: E402
from analysis.inverse.threads import decision_threads  # noqa: E402


def decisions(sel: Selector, n: int, seed: int, positive: bool = True) -> tuple[list, np.ndarray, np.ndarray]:
    """n random decisions (current gaits of both directions, targets |U(-1.2, 1.2)| when positive): results, wall
    and thread CPU times (ms)."""
    cases = random_cases(seed, n)
    out, wall, cpu = [], [], []
    for i in range(n):
        target = abs(cases.target[i]) if positive else cases.target[i]
        t0, c0 = time.perf_counter(), time.thread_time()
        out.append(sel.select(cases.current[i], float(target), Weights(*cases.weights[i]), i))
        cpu.append(time.thread_time() - c0)
        wall.append(time.perf_counter() - t0)
    return out, 1e3 * np.array(wall), 1e3 * np.array(cpu)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--models", required=True)
    ap.add_argument("--material", default="pdms-1-10")
    ap.add_argument("--requests", type=int, default=1000)
    ap.add_argument("--latency-decisions", type=int, default=300)
    ap.add_argument("--max-power", type=float, default=2.0)
    args = ap.parse_args()
    decision_threads(1)
    families = [f for f in ("dnn", "dnn-ens5", "lstm") if (Path(args.models) / args.material / f"{f}.json").exists()]
    print(f"models {args.models} ({args.material}): {', '.join(families)}; one torch thread, one BLAS thread")
    for family in families:
        model = load_forward_model(args.models, args.material, family)
        decision_threads(1)
        sel = Selector(model, "gps")
        res, _, _ = decisions(sel, args.requests, 1)
        backward = sum(int(r.gait[4]) for r in res)
        outside = sum(not r.inside for r in res)
        print(f"{family:9s} trained directions {sel.directions}: {backward} backward gaits chosen and {outside} "
              f"outside the domain over {len(res)} random positive requests")
        cap = Selector(model, "gps", risk=Risk(max_power_w=args.max_power))
        res, _, _ = decisions(cap, args.requests, 2, positive=False)
        over = sum(r.power_w + Z90 * r.power_sigma_w > args.max_power + 1e-9 for r in res)
        top = max(r.power_w + Z90 * r.power_sigma_w for r in res)
        free, _, _ = decisions(Selector(model, "gps"), args.requests, 2, positive=False)
        over_free = sum(r.power_w + Z90 * r.power_sigma_w > args.max_power for r in free)
        print(f"{family:9s} --max-power {args.max_power:g}: {over} of {len(res)} commanded gaits over the ceiling "
              f"on the 90 % upper bound (highest {top:.3f} W); without the ceiling {over_free} would be")
        for kappa in (0.0, 1.0):
            lat = Selector(model, "gps", risk=Risk(kappa=kappa))
            _, wall, cpu = decisions(lat, args.latency_decisions, 3)
            print(f"{family:9s} kappa {kappa:g} latency: wall p50 {np.median(wall):.2f} / p99 "
                  f"{np.quantile(wall, 0.99):.2f} ms, thread CPU p50 {np.median(cpu):.2f} / p99 "
                  f"{np.quantile(cpu, 0.99):.2f} ms ({args.latency_decisions} decisions)")


if __name__ == "__main__":
    main()
