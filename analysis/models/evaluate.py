"""The paper's model table: average error (N, W) and runtime per family and material on the test split and the holdout,
with the noise floor (cycle-to-cycle standard deviation over the used cycles) beside every error, and the calibrated
90 % intervals' coverage, mean width and (ensembles) the spread-vs-error rank correlation."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.dataset import DatasetError
from analysis.models.artifacts import find_cards, load_model, model_name
from analysis.models.calibration import absence
from analysis.models.data import MaterialData, dataset_materials, load_material
from analysis.models.predict import ForwardModel
from analysis.models.training import torch_threads

SPLITS = ("test", "holdout")
#: interval columns (NaN for a model without a calibration; the Spearman ones for ensembles only)
INTERVAL_COLUMNS = ("thrust_cover90", "power_cover90", "thrust_width90_n", "power_width90_w", "thrust_spearman",
                    "power_spearman")
COLUMNS = ("material", "family", "split", "gaits", "thrust_mae_n", "thrust_noise_n", "thrust_vs_noise",
           "power_mae_w", "power_noise_w", "power_vs_noise", "thrust_mae_truth_n", "power_mae_truth_w",
           *INTERVAL_COLUMNS, "latency_1_us", "batch_gaits_per_s", "note")


def interval_metrics(model: ForwardModel, x: np.ndarray, y: np.ndarray, level: float = 0.9) -> dict[str, float]:
    """Coverage of the `level` intervals, their mean width and (ensembles) the Spearman rank correlation between
    the spread and the absolute error, per target, on gaits x (N, 5) with measured y (N, 2); NaN where undefined."""
    from scipy.stats import spearmanr

    out = dict.fromkeys(INTERVAL_COLUMNS, float("nan"))
    if model.calibration is None or len(x) == 0:
        return out
    xf = np.ascontiguousarray(x, dtype=np.float32)
    lo, hi = model.interval(xf, level)
    mu, spread = model.predict_spread(xf)
    cover = ((y >= lo) & (y <= hi)).mean(axis=0)
    width = (hi - lo).astype(np.float64).mean(axis=0)
    err = np.abs(y - mu)
    for k, t in enumerate(("thrust", "power")):
        out[f"{t}_cover90"] = float(cover[k])
        out[f"{t}_width90_{'n' if t == 'thrust' else 'w'}"] = float(width[k])
        if model.members > 1 and len(x) > 2:
            out[f"{t}_spearman"] = float(spearmanr(spread[:, k], err[:, k]).statistic)
    return out


def runtime(model: ForwardModel, x: np.ndarray, clock: Callable[[], float], reps: int = 50) -> tuple[float, float]:
    """(median single-gait latency in microseconds, batched throughput in gaits/s on `x` tiled to 4096), one thread."""
    one = np.ascontiguousarray(x[:1], dtype=np.float32)
    batch = np.ascontiguousarray(np.resize(x.astype(np.float32), (4096, x.shape[1])))
    with torch_threads(1):
        model.predict(one)
        times = []
        for _ in range(reps):
            t0 = clock()
            model.predict(one)
            times.append(clock() - t0)
        model.predict(batch)
        t0 = clock()
        n = 3
        for _ in range(n):
            model.predict(batch)
        per_s = n * len(batch) / max(clock() - t0, 1e-12)
    return float(np.median(times) * 1e6), float(per_s)


def calibration_gaits(card: dict[str, Any], data: MaterialData) -> np.ndarray:
    """(N,) bool: the gaits of `data` that calibrated the card's intervals (by the ids the card stores; cards
    without stored ids: the calibration split recomputed from the card's training settings)."""
    ids = (card.get("calibration") or {}).get("gait_ids")
    if ids is not None:
        return data.gaits.gait_id.isin(set(ids)).to_numpy()
    t = card["training"]
    return data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"],
                      t.get("cal_fraction", 0.0), t.get("cal_scheme", "random")).cal


def _rows(model: ForwardModel, card: dict[str, Any], data: MaterialData, clock: Callable[[], float]) -> list[dict]:
    t = card["training"]
    split = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"],
                       t.get("cal_fraction", 0.0), t.get("cal_scheme", "random"))
    held = data.split(True, t["test_fraction"], t["val_fraction"], t["split_seed"]).holdout
    # never a figure on a gait that calibrated the intervals: a card calibrated on part of the holdout ('holdout'
    # scheme) is evaluated on the rest of it
    cal = calibration_gaits(card, data) if model.calibration is not None else np.zeros(len(data.gaits), bool)
    n_cal_held = int((held & cal).sum())
    held = held & ~cal
    same = card["dataset"]["checksum_sha256"] == data.checksum
    pred = model.predict(data.x.astype(np.float32)).astype(np.float64)
    err = np.abs(pred - data.y)
    truth = None
    if {"truth_thrust_n", "truth_power_w"} <= set(data.gaits.columns):
        truth = np.abs(pred - data.gaits[["truth_thrust_n", "truth_power_w"]].to_numpy(np.float64))
    lat, thr = runtime(model, data.x, clock)
    rows = []
    for name in SPLITS:
        m = held if name == "holdout" else split.test
        note = [] if same else ["dataset differs from the training dataset"]
        if name == "holdout" and not t["holdout"]:
            note.append("holdout was in training")
        if name == "holdout" and n_cal_held:
            note.append(f"holdout less its {n_cal_held} calibration gaits")
        if model.calibration is None:
            note.append(f"no intervals ({absence(card)[0]})")
        e, noise = err[m].mean(axis=0), data.noise[m].mean(axis=0)
        rows.append({
            "material": data.material, "family": model.name, "split": name, "gaits": int(m.sum()),
            "thrust_mae_n": e[0], "thrust_noise_n": noise[0], "thrust_vs_noise": e[0] / noise[0],
            "power_mae_w": e[1], "power_noise_w": noise[1], "power_vs_noise": e[1] / noise[1],
            "thrust_mae_truth_n": truth[m, 0].mean() if truth is not None else np.nan,
            "power_mae_truth_w": truth[m, 1].mean() if truth is not None else np.nan,
            **interval_metrics(model, data.x[m], data.y[m]),
            "latency_1_us": lat, "batch_gaits_per_s": thr, "note": "; ".join(note),
        })
    return rows


def evaluate(models_dir: Path | str, dataset_dir: Path | str, clock: Callable[[], float],
             families: tuple[str, ...] | None = None) -> pd.DataFrame:
    """One row per (material, family, split) for every model under MODELS whose material the dataset holds."""
    cards = find_cards(models_dir)
    if not cards:
        raise DatasetError(f"{models_dir}: no model cards (MATERIAL/FAMILY.json); train with `finbench train`")
    present = set(dataset_materials(dataset_dir))  # a missing, damaged or foreign dataset says so itself
    rows: list[dict] = []
    cache: dict[str, MaterialData] = {}
    no_intervals: dict[str, str] = {}
    for path in cards:
        net, card = load_model(path)
        if families and card["family"] not in families and model_name(card) not in families:
            continue
        material = card["material"]
        if material not in present:  # only a material the dataset does not hold is skipped
            continue
        if material not in cache:
            cache[material] = load_material(dataset_dir, material)
        with warnings.catch_warnings():  # a format-1 card: the table's note says it (no intervals)
            warnings.simplefilter("ignore")
            fm = ForwardModel(net, card)
        rows += _rows(fm, card, cache[material], clock)
        if fm.calibration is None:
            no_intervals[f"{material}/{fm.name}"] = "; ".join(absence(card))
    if not rows:
        raise DatasetError(f"{dataset_dir}: holds none of the materials of the models under {models_dir}")
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    table.attrs["no_intervals"] = no_intervals  # model -> why it has no intervals and the fix
    return table


def _fmt(v: Any, col: str) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, (int, np.integer)):
        return str(v)
    if v != v:  # NaN
        return "-"
    if col.endswith("_per_s"):
        return f"{v:,.0f}"
    if col.startswith("latency"):
        return f"{v:.0f}"
    if col.endswith("_vs_noise"):
        return f"{v:.2f}x"
    if col.endswith("_cover90"):
        return f"{100 * v:.1f}%"
    if col.endswith("_spearman"):
        return f"{v:.2f}"
    return f"{v:.4f}"


def to_text(table: pd.DataFrame) -> str:
    """Fixed-width table for the terminal."""
    cells = [[_fmt(v, c) for c, v in row.items()] for _, row in table.iterrows()]
    widths = [max(len(c), *(len(r[i]) for r in cells)) if cells else len(c) for i, c in enumerate(table.columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(table.columns, widths, strict=True))]
    lines += ["  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True)) for r in cells]
    return "\n".join(lines)


def to_markdown(table: pd.DataFrame) -> str:
    """GitHub Markdown table."""
    head = "| " + " | ".join(table.columns) + " |"
    sep = "|" + "|".join("---" for _ in table.columns) + "|"
    body = ["| " + " | ".join(_fmt(v, c) for c, v in row.items()) + " |" for _, row in table.iterrows()]
    return "\n".join([head, sep, *body]) + "\n"


def ranking(table: pd.DataFrame, split: str = "holdout") -> list[str]:
    """Families ordered by mean thrust error on `split` over the materials (best first)."""
    sub = table[table.split == split]
    return list(sub.groupby("family")["thrust_mae_n"].mean().sort_values().index)


def coverage_table(table: pd.DataFrame) -> pd.DataFrame:
    """The interval columns of an evaluation table (material, model, split, coverage, width, Spearman), for the rows
    of calibrated models."""
    cols = ["material", "family", "split", "gaits", *INTERVAL_COLUMNS]
    return table.loc[table.thrust_cover90.notna(), cols].reset_index(drop=True)


__all__ = ["calibration_gaits", "coverage_table", "evaluate", "interval_metrics", "ranking", "runtime", "to_markdown",
           "to_text"]
