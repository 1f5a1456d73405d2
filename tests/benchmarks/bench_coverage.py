"""Benchmark: coverage of the calibrated 90 % prediction intervals on the paper's holdout (issue 16, acceptance).

    python tests/benchmarks/bench_coverage.py CACHE [--materials rigid,pdms-1-10,pdms-1-20] [--lstm]
                                                    [--record-only] [--calibration planes,random]
                                                    [--fraction 0.15] [--members 5] [--beta 0,0.3,1,inf]

For each fin: record the paper's table WITH backward twins (1,728 gaits) from sim://MATERIAL?seed=1&speed=max with
the real `finbench run` (one fin at a time: parallel runs on two cores lose samples), extract it, then train a
5-DNN ensemble (and with --lstm the single LSTM) on the training split, calibrate it (docs/models.md, "Prediction
intervals") and print, per target, the 90 % interval coverage, mean width and (ensembles) the spread-vs-error
Spearman correlation on the holdout (domain.tables.in_holdout, also split by how many holdout planes a gait lies
on) and the test split. Target: 88-92 % on the holdout for every fin, thrust and power. --beta also prints the
holdout coverage had the ensemble's spread floor been another multiple of the median spread (from the card's
stored residuals and spreads, no retraining). CACHE keeps the campaigns, datasets and models
(CACHE/models/SCHEME-FRACTION): a rerun measures only (delete that folder to retrain). Figures are printed, never
asserted. Measured table: docs/models.md, "Coverage on the simulated campaigns".
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

import numpy as np  # noqa: E402

from analysis.models.artifacts import model_paths, save_model  # noqa: E402
from analysis.models.data import MaterialData, load_material  # noqa: E402
from analysis.models.evaluate import interval_metrics  # noqa: E402
from analysis.models.predict import ForwardModel  # noqa: E402
from analysis.models.training import TrainSettings, torch_threads, train, train_ensemble  # noqa: E402
from domain.materials import MATERIALS  # noqa: E402
from domain.tables import HOLDOUT_AMPLITUDE_DEG, HOLDOUT_FREQUENCY_HZ, HOLDOUT_OFFSET_DEG  # noqa: E402
from tests.analysis.sim_campaign import campaign_text, run_campaign  # noqa: E402

PAPER_GRID = dict(stroke=[0, 15, 25, 32.5, 40, 55], pitch=[0, 15, 25, 32, 38, 55],
                  freq=[0.75, 1.0, 1.25, 1.5, 1.75, 2.0], offset=[-22.5, 0, 22.5, 45])


def dataset_for(cache: Path, material: str) -> Path:
    """CACHE/datasets/MATERIAL: recorded (CACHE/campaigns/MATERIAL) and extracted unless already there."""
    out = cache / "datasets" / material
    if (out / "meta.json").exists():
        return out
    runs = cache / "campaigns" / material
    t0 = time.perf_counter()
    if not (runs / "journal.jsonl").exists() or len(list(runs.glob("*.mcap"))) < 1728:
        if runs.exists():  # a partial campaign: resume exactly the gaits not done
            subprocess.run([sys.executable, "-m", "bench", "resume", str(runs), "--yes"], check=True)
        else:
            run_campaign(runs, campaign_text(material, **PAPER_GRID, directions=("forward", "backward"),
                                             rest_s=0.3, max_loss=0.01))
        print(f"{material}: recorded 1,728 gaits in {time.perf_counter() - t0:.0f} s", flush=True)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "bench", "extract", str(runs), "-o", str(out)], check=True,
                   capture_output=True)
    print(f"{material}: extracted in {time.perf_counter() - t0:.0f} s -> {out}", flush=True)
    return out


def model_for(cache: Path, data: MaterialData, name: str, scheme: str, fraction: float, members: int) -> ForwardModel:
    """CACHE/models/<scheme>-<fraction>/MATERIAL/NAME: trained (DNN ensemble or the single LSTM) unless there."""
    models = cache / "models" / f"{scheme}-{fraction:g}"
    card = model_paths(models, data.material, name)[1]
    if not card.exists():
        settings = TrainSettings(seed=0, cal_fraction=fraction, cal_scheme=scheme)
        t0 = time.perf_counter()
        if members > 1:
            model, report = train_ensemble(data, "dnn", members, settings, progress=False)
        else:
            model, report = train(data, name, settings, progress=False)
        save_model(model, data, report, models, overwrite=True)
        print(f"  trained {data.material} {name} ({scheme} calibration, {report['calibration']['gaits']} gaits) in "
              f"{time.perf_counter() - t0:.0f} s; split {report['split']}", flush=True)
    return ForwardModel.load(card)


def planes(data: MaterialData) -> np.ndarray:
    """How many of the paper's holdout planes (1.25 Hz, SPO 0, stroke 25, pitch 25) each gait lies on."""
    g = data.gaits
    return (np.isclose(g.frequency_hz, HOLDOUT_FREQUENCY_HZ).astype(int)
            + np.isclose(g.stroke_pitch_offset_deg, HOLDOUT_OFFSET_DEG)
            + np.isclose(g.stroke_amplitude_deg, HOLDOUT_AMPLITUDE_DEG)
            + np.isclose(g.pitch_amplitude_deg, HOLDOUT_AMPLITUDE_DEG))


def measure(fm: ForwardModel, data: MaterialData) -> list[dict]:
    """Rows of the coverage table: holdout (and by number of holdout planes), test and the calibration split."""
    t = fm.card["training"]
    split = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"], t["cal_fraction"],
                       t["cal_scheme"])
    k = planes(data)
    parts = {"holdout": split.holdout, "test": split.test,
             "holdout, 1 plane": split.holdout & (k == 1), "holdout, 2+ planes": split.holdout & (k >= 2)}
    rows = []
    for name, m in parts.items():
        r = interval_metrics(fm, data.x[m], data.y[m])
        mu = fm.predict(data.x[m].astype(np.float32))
        mae = np.abs(mu - data.y[m]).mean(axis=0)
        rows.append({"material": data.material, "model": fm.name, "scheme": t["cal_scheme"],
                     "cal gaits": fm.calibration.gaits, "split": name, "gaits": int(m.sum()),
                     "thrust mae": mae[0], "power mae": mae[1], **r})
    return rows


def beta_study(fm: ForwardModel, data: MaterialData, fractions: list[float]) -> None:
    """Holdout coverage and mean width had the spread's floor beta been another fraction of the median calibration
    spread (inf: constant width), recomputed from the card's stored residuals and spreads (no retraining)."""
    from analysis.models.base import TARGETS
    from analysis.models.calibration import conformal_quantile, decode_f32

    t = fm.card["training"]
    split = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"], t["cal_fraction"],
                       t["cal_scheme"])
    x, y = data.x[split.holdout].astype(np.float32), data.y[split.holdout]
    mu, spread = fm.predict_spread(x)
    for frac in fractions:
        cells = []
        for k, name in enumerate(TARGETS):
            c = fm.card["calibration"]["targets"][name]
            res, sp = decode_f32(c["abs_residuals_f32_b64"]), decode_f32(c["spreads_f32_b64"])
            if np.isinf(frac):
                q, half = conformal_quantile(res, 0.9), np.full(len(x), conformal_quantile(res, 0.9))
            else:
                beta = max(frac * float(np.median(sp)), 1e-9)
                q = conformal_quantile(res / (sp + beta), 0.9)
                half = q * (spread[:, k] + beta)
            cover = float((np.abs(y[:, k] - mu[:, k]) <= half).mean())
            cells.append(f"{name} {100 * cover:.1f} % width {2 * half.mean():.4f}")
        print(f"  {data.material} beta = {frac:g} x median spread: {' | '.join(cells)}", flush=True)


def print_table(rows: list[dict]) -> None:
    """The coverage table as Markdown (the form docs/models.md quotes)."""
    print("| fin | model | calibration | cal gaits | split | gaits | thrust cover | power cover | thrust width (N) | "
          "power width (W) | thrust MAE (N) | power MAE (W) | spread-error rho T / P |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        rho = (f"{r['thrust_spearman']:.2f} / {r['power_spearman']:.2f}" if r["thrust_spearman"] == r["thrust_spearman"]
               else "-")
        print(f"| {r['material']} | {r['model']} | {r['scheme']} | {r['cal gaits']} | {r['split']} | {r['gaits']} | "
              f"{100 * r['thrust_cover90']:.1f} % | {100 * r['power_cover90']:.1f} % | {r['thrust_width90_n']:.4f} | "
              f"{r['power_width90_w']:.4f} | {r['thrust mae']:.4f} | {r['power mae']:.4f} | {rho} |", flush=True)


def main() -> None:
    """Record (if needed), train, calibrate and print the coverage table."""
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cache", type=Path, help="folder for campaigns, datasets and models (reused by reruns)")
    ap.add_argument("--materials", default=",".join(MATERIALS))
    ap.add_argument("--record-only", action="store_true", help="record and extract, nothing else")
    ap.add_argument("--calibration", default="planes", help="calibration schemes to compare (planes,random)")
    ap.add_argument("--fraction", type=float, default=0.15, help="calibration fraction of the non-holdout gaits")
    ap.add_argument("--members", type=int, default=5)
    ap.add_argument("--lstm", action="store_true", help="also the single LSTM (constant-width intervals)")
    ap.add_argument("--beta", default="", help="also: holdout coverage with other spread floors, e.g. 0,0.1,1,inf")
    args = ap.parse_args()
    materials = [m.strip() for m in args.materials.split(",") if m.strip()]
    datasets = {m: dataset_for(args.cache, m) for m in materials}
    if args.record_only:
        return
    rows = []
    with torch_threads(1):
        for m, ds in datasets.items():
            data = load_material(ds, m)
            for scheme in args.calibration.split(","):
                names = [(f"dnn-ens{args.members}", args.members)] + ([("lstm", 1)] if args.lstm else [])
                for name, members in names:
                    fm = model_for(args.cache, data, name, scheme, args.fraction, members)
                    rows += measure(fm, data)
                    if args.beta and members > 1:
                        beta_study(fm, data, [float(v) for v in args.beta.split(",")])
    print_table(rows)


if __name__ == "__main__":
    main()
