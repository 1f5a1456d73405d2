"""Forward-model benchmark: training time (all families, three materials), latency/throughput, LSTM grid; prints all.

    python tests/benchmarks/bench_models.py [--datasets DIR...] [--out DIR] [--quick]

Without --datasets it writes the three synthetic datasets of tests/analysis/synthetic_dataset.py (100 phase bins, as
`finbench extract` writes). Targets (issue 7): DNN >= 100,000 gaits/s batched, LSTM >= 5,000 gaits/s batched, every
family < 2 ms for one gait, the LSTM grid for one material <= 60 s, training everything for three materials <= 20 min.
Figures are printed, never asserted.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis.models import FAMILIES  # noqa: E402
from analysis.models.artifacts import model_paths, save_model  # noqa: E402
from analysis.models.data import load_material  # noqa: E402
from analysis.models.evaluate import evaluate, ranking, to_markdown, to_text  # noqa: E402
from analysis.models.interpolate import predict_grid  # noqa: E402
from analysis.models.predict import ForwardModel  # noqa: E402
from analysis.models.training import TrainSettings, torch_threads, train  # noqa: E402
from domain.tables import GRID_POINTS  # noqa: E402
from tests.analysis.synthetic_dataset import MATERIALS, write_synthetic_dataset  # noqa: E402


def train_all(datasets: list[Path], models: Path, settings: TrainSettings) -> float:
    """Train every family for every dataset's material; print per-model times; return the total seconds."""
    t_all = time.perf_counter()
    for ds in datasets:
        data = load_material(ds)
        for family in FAMILIES:
            t0 = time.perf_counter()
            model, report = train(data, family, settings, progress=False)
            save_model(model, data, report, models, overwrite=True)
            m = report["metrics"]
            print(f"train {data.material:10s} {family:8s} {time.perf_counter() - t0:7.1f} s  "
                  f"epochs {report['fit'].get('epochs_run', '-')!s:>5}  test {m['test']['thrust_mae_n']:.4f} N "
                  f"{m['test']['power_mae_w']:.4f} W  holdout {m['holdout']['thrust_mae_n']:.4f} N "
                  f"{m['holdout']['power_mae_w']:.4f} W", flush=True)
    return time.perf_counter() - t_all


def latency(fm: ForwardModel, x: np.ndarray, calls: int = 2000) -> tuple[float, float]:
    """(p50, p99) single-gait latency in microseconds."""
    one = np.ascontiguousarray(x[:1])
    for _ in range(50):
        fm.predict(one)
    t = np.empty(calls)
    for i in range(calls):
        t0 = time.perf_counter()
        fm.predict(one)
        t[i] = time.perf_counter() - t0
    return float(np.percentile(t, 50) * 1e6), float(np.percentile(t, 99) * 1e6)


def throughput(fm: ForwardModel, x: np.ndarray, batch: int, seconds: float = 1.0) -> float:
    """Gaits per second at a given batch size."""
    b = np.ascontiguousarray(np.resize(x, (batch, x.shape[1])))
    fm.predict(b)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        fm.predict(b)
        n += batch
    return n / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--datasets", nargs="*", type=Path, help="dataset directories (one material each)")
    ap.add_argument("--out", type=Path, default=None, help="work directory (default: a temporary one)")
    ap.add_argument("--quick", action="store_true", help="short training (smoke run of this script)")
    ap.add_argument("--skip-train", action="store_true", help="reuse OUT/models and the datasets (re-measure only)")
    args = ap.parse_args()
    work = args.out or Path(tempfile.mkdtemp(prefix="bench_models_"))
    work.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(1)
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}, work {work}")
    synthetic = [work / f"dataset_{m}" for m in MATERIALS]
    if args.datasets:
        datasets = args.datasets
    elif args.skip_train:
        datasets = synthetic
    else:
        datasets = [write_synthetic_dataset(synthetic[i], m, seed=i, bins=100) for i, m in enumerate(MATERIALS)]
    models = work / "models"
    if not args.skip_train:
        settings = TrainSettings(max_epochs=20 if args.quick else None, threads=1, device="cpu")
        total = train_all(datasets, models, settings)
        print(f"TRAINING all {len(FAMILIES)} families x {len(datasets)} materials, one thread: {total:.1f} s "
              f"({total / 60:.1f} min; target <= 20 min)")

    data = load_material(datasets[0])
    x = data.x.astype(np.float32)
    print("\nfamily    p50_us   p99_us   gaits/s@1   gaits/s@16   gaits/s@4096   (one thread)")
    for family in FAMILIES:
        fm = ForwardModel.load(model_paths(models, data.material, family)[1])
        p50, p99 = latency(fm, x)
        rates = [throughput(fm, x, b) for b in (1, 16, 4096)]
        print(f"{family:8s} {p50:8.1f} {p99:8.1f} {rates[0]:11,.0f} {rates[1]:12,.0f} {rates[2]:14,.0f}", flush=True)
        if fm.fast is not None:  # the same model through nn.Module, for comparison with the dense fast path
            slow = ForwardModel(fm.net, fm.card, fast=False)
            p50, p99 = latency(slow, x)
            rates = [throughput(slow, x, b) for b in (1, 16, 4096)]
            print(f"{'(module)':8s} {p50:8.1f} {p99:8.1f} {rates[0]:11,.0f} {rates[1]:12,.0f} {rates[2]:14,.0f}",
                  flush=True)

    lstm = ForwardModel.load(model_paths(models, data.material, "lstm")[1])
    for threads in (1, 2):
        with torch_threads(threads):
            t0 = time.perf_counter()
            grid = predict_grid(lstm)
            dt = time.perf_counter() - t0
        print(f"GRID lstm {data.material}: {len(grid):,} gaits (described grid {GRID_POINTS:,}) in {dt:.1f} s "
              f"with {threads} thread(s) ({len(grid) / dt:,.0f} gaits/s; target <= 60 s)")

    table = pd.concat([evaluate(models, ds, time.perf_counter) for ds in datasets], ignore_index=True)
    table = table.drop_duplicates(["material", "family", "split"]).sort_values(["split", "material"], kind="stable")
    print("\n" + to_text(table))
    for split in ("test", "holdout"):
        print(f"ranking by mean thrust error ({split}): {' < '.join(ranking(table, split))}")
    (work / "evaluation.md").write_text(to_markdown(table))
    table.to_csv(work / "evaluation.csv", index=False)
    print(f"wrote {work / 'evaluation.md'}")


if __name__ == "__main__":
    main()
