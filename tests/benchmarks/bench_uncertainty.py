"""Benchmark: the cost of `predict_sigma` (mean and calibrated sigma in one batched call) against `predict`, one
torch thread, thread CPU time beside wall time; and the batched ensemble against a loop over its members.

    python tests/benchmarks/bench_uncertainty.py [--models MODELS --material M] [--members 5] [--calls 3000]

Without --models it trains, on a synthetic dataset (tests/analysis/synthetic_dataset.py), a 5-member DNN ensemble
(3 x 128, the default), a 5-member 3 x 64 DNN ensemble, a 2-member CNN and LSTM ensemble and the single DNN and
LSTM, each with a short budget (the cost of a call does not depend on how well the weights fit). Prints p50 and p99
per batch size (1, 16, 100, 256 gaits) in microseconds. Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis.models.artifacts import find_cards, save_model  # noqa: E402
from analysis.models.data import load_material  # noqa: E402
from analysis.models.predict import ForwardModel  # noqa: E402
from analysis.models.training import TrainSettings, torch_threads, train, train_ensemble  # noqa: E402
from tests.analysis.synthetic_dataset import write_synthetic_dataset  # noqa: E402

BATCHES = (1, 16, 100, 256)


def timed(fn, x: np.ndarray, calls: int) -> tuple[float, float, float, float]:
    """(p50 thread CPU, p99 thread CPU, p50 wall, p99 wall) in microseconds of `calls` calls of fn(x)."""
    for _ in range(min(200, calls)):
        fn(x)
    cpu = np.empty(calls)
    wall = np.empty(calls)
    for i in range(calls):
        w0, c0 = time.perf_counter_ns(), time.thread_time_ns()
        fn(x)
        cpu[i], wall[i] = time.thread_time_ns() - c0, time.perf_counter_ns() - w0
    q = np.percentile
    return q(cpu, 50) / 1e3, q(cpu, 99) / 1e3, q(wall, 50) / 1e3, q(wall, 99) / 1e3


def train_models(out: Path) -> Path:
    """Short-budget models on a synthetic dataset; returns MODELS (the narrow ensemble under MODELS/narrow)."""
    ds = write_synthetic_dataset(out / "dataset", material="pdms-1-10", seed=1, bins=20)
    data = load_material(ds)
    models = out / "models"
    quick = TrainSettings(max_epochs=20, patience=20, cal_scheme="random")  # a call's cost is the same either way
    few = TrainSettings(max_epochs=2, cal_scheme="random")
    narrow = TrainSettings(max_epochs=20, patience=20, cal_scheme="random", architecture={"width": 64, "layers": 3})
    for fam in ("dnn", "lstm"):
        model, report = train(data, fam, quick, progress=False)
        save_model(model, data, report, models)
    for fam, n, settings, where in (("dnn", 5, quick, models), ("cnn", 2, few, models), ("lstm", 2, few, models),
                                    ("dnn", 5, narrow, models / "narrow")):
        ens, report = train_ensemble(data, fam, n, settings, progress=False)
        save_model(ens, data, report, where)
    return models


def main() -> None:
    """Time predict and predict_sigma for every model found."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--calls", type=int, default=3000)
    args = ap.parse_args()
    tmp = None
    if args.models is None:
        tmp = tempfile.TemporaryDirectory()
        print("training short-budget models on a synthetic dataset ...", flush=True)
        args.models = train_models(Path(tmp.name))
    cards = find_cards(args.models) + find_cards(args.models / "narrow")
    rng = np.random.default_rng(0)
    gaits = np.column_stack([rng.uniform(0.75, 2.0, 256), rng.uniform(0, 55, 256), rng.uniform(0, 55, 256),
                             rng.uniform(-22.5, 45, 256), rng.integers(0, 2, 256)]).astype(np.float32)
    print(f"torch {torch.__version__}, 1 intra-op thread; microseconds per call: thread CPU p50 / p99 | wall p50 / "
          f"p99 ({args.calls} calls each)")
    with torch_threads(1):
        for card in cards:
            fm = ForwardModel.load(card)
            arch = "x".join(str(v) for v in fm.card["architecture"].values())
            calls = args.calls if fm.family != "lstm" and fm.family != "cnn" else max(args.calls // 10, 100)
            print(f"\n{fm.name} ({arch}, {fm.members} member{'s' * (fm.members > 1)}, batched: {fm.batched})")
            for n in BATCHES:
                x = np.ascontiguousarray(gaits[:n])
                p = timed(fm.predict, x, calls)
                s = timed(fm.predict_sigma, x, calls)
                line = (f"  {n:4d} gaits  predict {p[0]:7.1f} / {p[1]:7.1f} | {p[2]:7.1f} / {p[3]:7.1f}   "
                        f"predict_sigma {s[0]:7.1f} / {s[1]:7.1f} | {s[2]:7.1f} / {s[3]:7.1f}")
                if fm.members > 1:
                    t = torch.from_numpy(x)

                    def loop(_x: np.ndarray, fm: ForwardModel = fm, t: torch.Tensor = t) -> None:
                        with torch.inference_mode():
                            out = torch.stack([m(t) for m in fm.net.members])
                            torch.std_mean(out, dim=0)

                    lp = timed(loop, x, calls)
                    line += f"   member loop (modules) {lp[0]:7.1f} / {lp[1]:7.1f}"
                print(line, flush=True)
    if tmp:
        tmp.cleanup()


if __name__ == "__main__":
    main()
