"""Benchmark of the inverse selector: latency, evaluations, memory, model sizes, quality, and the sweep's time.

Run: python tests/benchmarks/bench_inverse.py [--models MODELS] [--quality-cases 500] [--full-sweep]
Prints every figure; asserts nothing. One torch thread (the vehicle computer's budget is one core).
"""

from __future__ import annotations

import argparse
import os
import resource
import time
import tracemalloc
from pathlib import Path

import numpy as np

from analysis.inverse import ALGORITHMS, Selector, Weights
from analysis.inverse.brute import BruteForce
from analysis.inverse.check import brute_losses, quality, random_cases, search_losses
from analysis.inverse.forward import AnalyticModel, ForwardModel, TorchForward
from analysis.inverse.threads import single_thread_blas


def torch_models(models_dir: str | None, material: str) -> dict[str, ForwardModel]:
    """DNN and LSTM forward models: trained ones from MODELS if given and present, else untrained instances of the
    same architectures (latency does not depend on the weights; say so in the output)."""
    import torch

    torch.set_num_threads(1)
    from analysis.models.neural import DNN, LSTM
    from analysis.models.predict import ForwardModel as Loaded

    out: dict[str, ForwardModel] = {}
    for family, net in (("dnn", DNN()), ("lstm", LSTM())):
        if models_dir and (Path(models_dir) / material / f"{family}.json").exists():
            out[f"{family} (trained, {models_dir})"] = TorchForward(Loaded.load(models_dir, material, family))
        else:
            out[f"{family} (untrained {net.architecture()})"] = TorchForward(
                Loaded(net, {"family": family, "material": material}))
    return out


def latency(model: ForwardModel, algorithm: str, n: int, seed: int = 0) -> dict[str, float]:
    """p50/p99 per-decision wall time and thread CPU time (ms), mean evaluations and model calls, over n random
    decisions. On a shared machine the wall p99 measures the other jobs (preemption); the CPU time does not."""
    sel = Selector(model, algorithm)
    cases = random_cases(seed, n)
    times, cpu, evals, calls = [], [], [], []
    for i in range(n):
        t0, c0 = time.perf_counter(), time.thread_time()
        r = sel.select(cases.current[i], cases.target[i], Weights(*cases.weights[i]), i)
        cpu.append(time.thread_time() - c0)
        times.append(time.perf_counter() - t0)
        evals.append(r.evaluations)
        calls.append(r.model_calls)
    t, c = 1e3 * np.array(times), 1e3 * np.array(cpu)
    return {"p50_ms": float(np.median(t)), "p99_ms": float(np.quantile(t, 0.99)), "max_ms": float(t.max()),
            "cpu_p50_ms": float(np.median(c)), "cpu_p99_ms": float(np.quantile(c, 0.99)),
            "evaluations": float(np.mean(evals)), "calls": float(np.mean(calls))}


def peak_memory(model: ForwardModel, algorithm: str) -> float:
    """Peak Python-heap allocation (KiB, tracemalloc) of building a selector and making 20 decisions."""
    tracemalloc.start()
    sel = Selector(model, algorithm)
    cases = random_cases(1, 20)
    for i in range(20):
        sel.select(cases.current[i], cases.target[i], Weights(*cases.weights[i]), i)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return peak / 1024


def model_size(model: ForwardModel) -> str:
    size = getattr(model, "size_bytes", None)
    return f"{size() / 1024:.1f} KiB" if callable(size) else "n/a"


def sweep_timing(model_name: str, models: str, family: str, chunk: int, jobs: int, full: bool) -> None:
    """Time one chunk of the sweep (or the whole sweep with --full-sweep) and extrapolate to 231 x 1000 x 3 x 2."""
    import tempfile

    from analysis.sweep import SweepSpec, chunks, run_sweep

    spec = SweepSpec(models=models, family=family, chunk_weights=chunk)
    n_chunks = len(chunks(spec))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_sweep(spec, tmp, jobs=jobs if full else 1, limit=None if full else 1, progress=full)
        dt = time.perf_counter() - t0
    if full:
        print(f"  full sweep ({model_name}): {n_chunks} chunks on {jobs} processes: {dt:.0f} s")
    else:
        print(f"  one chunk ({chunk} weights x 1010 requests, {model_name}): {dt:.1f} s; full sweep "
              f"({n_chunks} chunks) on {jobs} processes, extrapolated: {dt * n_chunks / jobs / 60:.1f} min")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--models", default=None, help="MODELS directory with trained dnn/lstm models")
    ap.add_argument("--material", default="pdms-1-10")
    ap.add_argument("--latency-cases", type=int, default=300)
    ap.add_argument("--quality-cases", type=int, default=500)
    ap.add_argument("--full-sweep", action="store_true", help="run the whole sweep instead of extrapolating")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--lstm-quality", action="store_true", help="also run the LSTM's dense-grid brute force (slow)")
    ap.add_argument("--lstm-sweep", action="store_true", help="also time one sweep chunk with the LSTM models")
    ap.add_argument("--no-sweep", action="store_true", help="skip the sweep timing")
    args = ap.parse_args()
    single_thread_blas()
    print(f"cores: {os.cpu_count()}; one torch thread and one BLAS thread per process; "
          f"load average {os.getloadavg()[0]:.1f} {os.getloadavg()[1]:.1f} {os.getloadavg()[2]:.1f}")
    models: dict[str, ForwardModel] = {"analytic": AnalyticModel(args.material)}
    try:
        models.update(torch_models(args.models, args.material))
    except ImportError as exc:
        print(f"torch models unavailable ({exc}); analytic only")
    print("\n== per-decision latency (single decision, one thread) ==")
    for name, model in models.items():
        print(f"{name}: model size {model_size(model)}")
        for algo in ALGORITHMS:
            r = latency(model, algo, args.latency_cases if "lstm" not in name else args.latency_cases // 3)
            print(f"  {algo:13s} p50 {r['p50_ms']:7.2f} ms  p99 {r['p99_ms']:7.2f} ms  max {r['max_ms']:7.2f} ms  "
                  f"(cpu p50 {r['cpu_p50_ms']:6.2f} p99 {r['cpu_p99_ms']:6.2f})  load {os.getloadavg()[0]:.1f}  "
                  f"evaluations {r['evaluations']:6.0f}  model calls {r['calls']:5.1f}  "
                  f"peak heap {peak_memory(model, algo):7.0f} KiB")
    print(f"  process max RSS so far: {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    print(f"\n== quality: {args.quality_cases} random cases vs brute force over the dense grid ==")
    for name, model in models.items():
        if "untrained" in name:
            print(f"{name}: skipped (an untrained net's losses can be ~0 or negative: the ratio means nothing)")
            continue
        if "lstm" in name and not args.lstm_quality:
            print(f"{name}: skipped (the dense-grid brute force would take ~{1.2e6 / 9e3 / 60:.0f} min)")
            continue
        brute = BruteForce(model)
        cases = random_cases(500, args.quality_cases)
        ref = brute_losses(brute, cases)
        print(f"{name}: grid {len(brute.gaits)} gaits")
        for algo in ALGORITHMS:
            loss, _ = search_losses(Selector(model, algo), cases)
            print("  " + quality(algo, loss, ref).line())
    if args.no_sweep:
        return
    print("\n== sweep (231 weights x 1000 requests x 3 materials x 2 request sets) ==")
    sweep_timing("analytic", "analytic", "dnn", 33, args.jobs, args.full_sweep)
    if args.models:
        sweep_timing("dnn", args.models, "dnn", 33, args.jobs, args.full_sweep)
        if args.lstm_sweep:
            sweep_timing("lstm", args.models, "lstm", 33, args.jobs, False)
    else:
        print("  dnn: needs trained models (--models MODELS); not timed")


if __name__ == "__main__":
    main()
