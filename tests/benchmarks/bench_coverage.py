"""Benchmark: coverage of the calibrated 90 % prediction intervals on the paper's holdout (issue 16, acceptance).

    python tests/benchmarks/bench_coverage.py CACHE [--materials rigid,pdms-1-10,pdms-1-20] [--lstm]
                                                    [--record-only] [--calibration holdout,planes,random]
                                                    [--fraction F] [--members 5] [--resplits 200]
                                                    [--study-fractions 0.3,0.5,0.7]

For each fin: record the paper's table WITH backward twins (1,728 gaits) from sim://MATERIAL?seed=1&speed=max with
the real `finbench run` (one fin at a time: parallel runs on two cores lose samples), extract it, then train a
5-DNN ensemble (and with --lstm the single LSTM) on the training split, calibrate it (docs/models.md, "Prediction
intervals"; default: half of the holdout's twin groups, seed 0) and print, per target, the 90 % interval coverage,
mean width and (ensembles) the spread-vs-error Spearman correlation on the holdout gaits NOT used for calibration
(the acceptance's figure; also split by how many holdout planes a gait lies on) and on the test split. Target:
88-92 % for every fin, thrust and power. With the holdout scheme, --resplits also recalibrates the same models on
other seeded draws of the holdout (no retraining) at each --study-fractions, and prints the coverage's mean, sd and
share of draws inside the band, the same for draws of single gaits (twins apart) and, at 0.5, other scores (spread
floors, constant width). CACHE keeps the campaigns, datasets and models (CACHE/models/SCHEME-FRACTION): a rerun
measures only (delete that folder to retrain). Figures are printed, never asserted. Measured table: docs/models.md,
"Coverage on the simulated campaigns".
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
from analysis.models.calibration import conformal_quantile  # noqa: E402
from analysis.models.data import MaterialData, load_material  # noqa: E402
from analysis.models.evaluate import calibration_gaits, interval_metrics  # noqa: E402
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


def model_for(cache: Path, data: MaterialData, name: str, scheme: str, fraction: float | None,
              members: int) -> ForwardModel:
    """CACHE/models/<scheme>-<fraction>/MATERIAL/NAME: trained (DNN ensemble or the single LSTM) unless there."""
    models = cache / "models" / f"{scheme}-{'default' if fraction is None else f'{fraction:g}'}"
    card = model_paths(models, data.material, name)[1]
    if not card.exists():
        settings = TrainSettings(seed=0, cal_fraction=fraction, cal_scheme=scheme)
        t0 = time.perf_counter()
        if members > 1:
            model, report = train_ensemble(data, "dnn", members, settings, progress=False)
        else:
            model, report = train(data, name, settings, progress=False)
        save_model(model, data, report, models, overwrite=True)
        print(f"  trained {data.material} {name} ({report['settings']['cal_scheme']} calibration, "
              f"{report['calibration']['gaits']} gaits) in {time.perf_counter() - t0:.0f} s; split {report['split']}",
              flush=True)
    return ForwardModel.load(card)


def planes(data: MaterialData) -> np.ndarray:
    """How many of the paper's holdout planes (1.25 Hz, SPO 0, stroke 25, pitch 25) each gait lies on."""
    g = data.gaits
    return (np.isclose(g.frequency_hz, HOLDOUT_FREQUENCY_HZ).astype(int)
            + np.isclose(g.stroke_pitch_offset_deg, HOLDOUT_OFFSET_DEG)
            + np.isclose(g.stroke_amplitude_deg, HOLDOUT_AMPLITUDE_DEG)
            + np.isclose(g.pitch_amplitude_deg, HOLDOUT_AMPLITUDE_DEG))


def measure(fm: ForwardModel, data: MaterialData) -> list[dict]:
    """Rows of the coverage table: the holdout less the gaits that calibrated the intervals (the acceptance's
    figure; all of the holdout for the planes/random schemes), by number of holdout planes, and the test split."""
    t = fm.card["training"]
    split = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"], t["cal_fraction"],
                       t["cal_scheme"])
    held = split.holdout & ~calibration_gaits(fm.card, data)
    k = planes(data)
    parts = {"holdout (not calibration)": held, "test": split.test,
             "  of it 1 plane": held & (k == 1), "  of it 2+ planes": held & (k >= 2)}
    rows = []
    for name, m in parts.items():
        r = interval_metrics(fm, data.x[m], data.y[m])
        mu = fm.predict(data.x[m].astype(np.float32))
        mae = np.abs(mu - data.y[m]).mean(axis=0)
        rows.append({"material": data.material, "model": fm.name, "scheme": t["cal_scheme"],
                     "cal gaits": fm.calibration.gaits, "split": name, "gaits": int(m.sum()),
                     "thrust mae": mae[0], "power mae": mae[1], **r})
    return rows


#: the scores the resplit study compares: name -> beta as a multiple of the median calibration spread (None: the
#: constant width of absolute residuals). 1 is finbench's (analysis.models.calibration.BETA_FRACTION)
SCORES = {"spread + median": 1.0, "spread + 0.3 median": 0.3, "spread alone": 0.0, "constant": None}


def _cover_width(res: np.ndarray, sp: np.ndarray | None, cal: np.ndarray, ev: np.ndarray,
                 beta_frac: float | None) -> tuple[float, float]:
    """Coverage on `ev` and mean width of the 90 % split-conformal interval calibrated on `cal` (one target)."""
    if beta_frac is None or sp is None:
        q = conformal_quantile(res[cal], 0.9)
        return float((res[ev] <= q).mean()), 2 * q
    beta = max(beta_frac * float(np.median(sp[cal])), 1e-9)
    q = conformal_quantile(res[cal] / (sp[cal] + beta), 0.9)
    half = q * (sp[ev] + beta)
    return float((res[ev] <= half).mean()), float(2 * half.mean())


def resplit_study(fm: ForwardModel, data: MaterialData, seeds: int,
                  fractions: list[float]) -> tuple[list[str], np.ndarray | None]:
    """How the holdout scheme's coverage varies with the calibration draw, with no retraining: the model's
    residuals and spreads on the holdout, recalibrated on `seeds` seeded draws (MaterialData.holdout_calibration)
    for each fraction and evaluated on the rest. Prints mean, sd and share of draws inside 88-92 % per target, for
    finbench's score; at 0.5 also per score (SCORES: width and coverage on 1 / 2+ holdout planes) and for draws
    of single gaits (twins apart). The seed-0 draw at finbench's fraction is the card's; no choice here is made
    per draw. Returns the lines and, at fraction 0.5, the (seeds, 2) coverages of the twin-group draws."""
    t = fm.card["training"]
    held = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"]).holdout
    mu, spread = fm.predict_spread(data.x.astype(np.float32))
    res = np.abs(data.y - mu.astype(np.float64))
    sp = spread.astype(np.float64) if fm.members > 1 else None
    k = planes(data)
    lines = []
    per_draw = None
    own = SCORES["spread + median"] if fm.members > 1 else None

    def draws(frac: float, twins: bool = True):
        idx = np.flatnonzero(held)
        for seed in range(seeds):
            if twins:
                cal = data.holdout_calibration(held, frac, seed)
            else:
                cal = np.zeros(len(held), bool)
                cal[np.random.default_rng([seed, 18]).permutation(idx)[:int(round(frac * len(idx)))]] = True
            yield cal, held & ~cal

    def summary(cov: np.ndarray) -> str:
        inside = np.mean((cov >= 0.88) & (cov <= 0.92))
        return f"{100 * cov.mean():.1f} +- {100 * cov.std():.1f} % (in band {100 * inside:.0f} %)"

    for frac in fractions:
        for twins in ((True, False) if frac == 0.5 else (True,)):
            cells = []
            for j, name in enumerate(("thrust", "power")):
                s_j = None if sp is None else sp[:, j]
                cov = np.array([_cover_width(res[:, j], s_j, c, e, own)[0] for c, e in draws(frac, twins)])
                cells.append(f"{name} {summary(cov)}")
                if frac == 0.5 and twins:
                    per_draw = cov[:, None] if per_draw is None else np.hstack([per_draw, cov[:, None]])
            what = "twin groups" if twins else "single gaits"
            lines.append(f"  {data.material} {fm.name} fraction {frac:g} ({what}, {seeds} draws): " + " | ".join(cells))
    if sp is not None and 0.5 in fractions:
        for score, bf in SCORES.items():
            cells = []
            for j, name in enumerate(("thrust", "power")):
                out = np.array([(*_cover_width(res[:, j], sp[:, j], c, e, bf),
                                 _cover_width(res[:, j], sp[:, j], c, e & (k == 1), bf)[0],
                                 _cover_width(res[:, j], sp[:, j], c, e & (k >= 2), bf)[0])
                                for c, e in draws(0.5)])
                m = out.mean(axis=0)
                cells.append(f"{name} cover {100 * m[0]:.1f} % width {m[1]:.4f} (1 plane {100 * m[2]:.1f} %, "
                             f"2+ {100 * m[3]:.1f} %)")
            lines.append(f"  {data.material} {fm.name} score '{score}': " + " | ".join(cells))
    for line in lines:
        print(line, flush=True)
    return lines, per_draw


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
    ap.add_argument("--calibration", default="holdout", help="calibration schemes to compare (holdout,planes,random)")
    ap.add_argument("--fraction", type=float, default=None, help="calibration fraction (default: the scheme's)")
    ap.add_argument("--members", type=int, default=5)
    ap.add_argument("--lstm", action="store_true", help="also the single LSTM (constant-width intervals)")
    ap.add_argument("--resplits", type=int, default=200,
                    help="holdout scheme: recalibrate on this many seeded draws of the holdout (0: none)")
    ap.add_argument("--study-fractions", default="0.3,0.5,0.7", help="calibration fractions of the resplit study")
    args = ap.parse_args()
    materials = [m.strip() for m in args.materials.split(",") if m.strip()]
    datasets = {m: dataset_for(args.cache, m) for m in materials}
    if args.record_only:
        return
    rows, study, joint = [], [], {}
    fractions = [float(v) for v in args.study_fractions.split(",") if v.strip()]
    with torch_threads(1):
        for m, ds in datasets.items():
            data = load_material(ds, m)
            for scheme in args.calibration.split(","):
                names = [(f"dnn-ens{args.members}", args.members)] + ([("lstm", 1)] if args.lstm else [])
                for name, members in names:
                    fm = model_for(args.cache, data, name, scheme, args.fraction, members)
                    rows += measure(fm, data)
                    if args.resplits and fm.card["training"]["cal_scheme"] == "holdout":
                        lines, per_draw = resplit_study(fm, data, args.resplits, fractions)
                        study += lines
                        if per_draw is not None:
                            joint.setdefault(name, []).append(per_draw)
    print_table(rows)
    if study:
        print("\nresplit study (the same models recalibrated on other seeded draws of the holdout):")
        print("\n".join(study))
    for name, parts in joint.items():  # the same seed draws the same twin groups on every fin
        cov = np.hstack(parts)
        inside = ((cov >= 0.88) & (cov <= 0.92)).all(axis=1)
        print(f"  {name}: all {cov.shape[1]} figures ({len(parts)} fins x thrust, power) inside 88-92 % in "
              f"{100 * inside.mean():.1f} % of the {len(cov)} draws (fraction 0.5)")


if __name__ == "__main__":
    main()
