"""With --models: the model cards, the forward-model table, the dense contour slices (masked outside each model's
validity domain) and the parity data (measured vs predicted, with the model's 90 % interval), attached to the
inputs. Models run with one torch intra-op thread."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.models.calibration import absence
from analysis.report.grid import add_grid_fom, mask_grid, predict_slices, read_grid_slices, slice_points
from analysis.report.inputs import ReportInputs
from analysis.report.tables import evaluation_table

#: families tried, in order, when the requested one is missing (the paper's best first)
FALLBACK = ("lstm", "dnn", "cnn", "mlp", "quartic", "linear")


def pick_family(cards: dict[str, set[str]], materials: list[str], wanted: str) -> str:
    """`wanted` when every material has it, else the first FALLBACK family covering the most materials."""
    def cover(f: str) -> int:
        return sum(f in cards.get(m, set()) for m in materials)

    if cover(wanted) == len(materials):
        return wanted
    best = max((wanted, *FALLBACK), key=cover)
    if cover(best) == 0:
        raise ValueError(f"no model under MODELS for {', '.join(materials)}; train with `finbench train`")
    return best


def attach_models(inp: ReportInputs, models: Path, family: str, grid_path: Path | None,
                  step: Callable[[str], None]) -> None:
    """Fill inp.cards, inp.evaluation and inp.grid (dense slices with the figure of merit) from MODELS."""
    from analysis.models.artifacts import find_cards, model_name, read_card

    models = Path(models)
    if not models.is_dir():
        raise ValueError(f"{models}: no such MODELS directory; train with `finbench train DATASET -o {models}`")
    paths = find_cards(models)
    if not paths:
        raise ValueError(f"{models}: no model cards (MATERIAL/FAMILY.json); train with `finbench train`")
    inp.cards = [read_card(p) for p in paths]
    have: dict[str, set[str]] = {}
    for c in inp.cards:  # a model answers to its family and its own name (dnn and dnn-ens5)
        have.setdefault(c["material"], set()).update({c["family"], model_name(c)})
    mats = [m for m in inp.materials if m in have]
    inp.models, inp.family = models, pick_family(have, mats, family)
    if inp.family != family:
        step(f"no {family} model for every material: contours from {inp.family}")
    from analysis.models.training import torch_threads

    with torch_threads(1):
        step("forward-model table (finbench evaluate)")
        inp.evaluation = evaluation_table(models, inp.dataset)
        points = slice_points(inp.frequency_hz, inp.offset_deg)
        with_family = [m for m in mats if inp.family in have[m]]
        if grid_path is not None:
            step(f"contour slices from {grid_path}")
            grid = mask_grid(read_grid_slices(grid_path, with_family, points), models, inp.family)
            inp.grid_source = f"interpolation grid {grid_path} ({inp.family}), stroke and pitch by 1 deg"
        else:
            step(f"predicting {len(points)} dense slices per material with {inp.family}")
            grid = predict_slices(models, inp.family, with_family, points)
            inp.grid_source = (f"forward model {inp.family}: dense grid (stroke and pitch by 1 deg) predicted for "
                               f"the report")
        inp.grid_source += "; blank outside the model's validity domain"
        inp.grid = add_grid_fom(grid, inp.gaits, inp.r_tip_m)
        step(f"parity: {inp.family} against the measured gaits")
        inp.parity, inp.domain_notes = parity_table(models, inp.family, with_family, inp.dataset)


def parity_table(models: Path, family: str, materials: list[str], dataset: Path) -> tuple[pd.DataFrame, list[str]]:
    """Per material, every gait of the model's test split and the paper's holdout (split 'test', 'holdout', or
    'calibration' for the holdout gaits that calibrated the intervals): measured and predicted thrust
    and power, the 90 % interval (NaN without a calibration) and whether the gait lies in the validity domain.
    Also one line per model about its domain (or why it has none)."""
    import warnings

    from analysis.models.data import load_material
    from analysis.models.predict import ForwardModel, gaits_array

    frames, notes = [], []
    for m in materials:
        with warnings.catch_warnings():  # a format-1 card: said in the notes instead
            warnings.simplefilter("ignore")
            model = ForwardModel.load(models, material=m, family=family)
        data = load_material(dataset, m)
        t = model.card["training"]
        split = data.split(t["holdout"], t["test_fraction"], t["val_fraction"], t["split_seed"],
                           t.get("cal_fraction", 0.0), t.get("cal_scheme", "random"))
        held = data.split(True, t["test_fraction"], t["val_fraction"], t["split_seed"]).holdout
        keep = split.test | held
        x = gaits_array(data.gaits[keep])
        pred = model.predict(x).astype(np.float64)
        lo = hi = np.full_like(pred, np.nan)
        if model.calibrated:
            lo, hi = (a.astype(np.float64) for a in model.interval(x))
        g = data.gaits[keep]
        # the holdout gaits that calibrated the intervals (--calibration holdout) are labelled apart: their
        # coverage is the calibration's own, not a test of it (finbench evaluate leaves them out likewise)
        cal_ids = set((model.card.get("calibration") or {}).get("gait_ids") or ())
        label = np.where(held[keep], "holdout", "test").astype(object)
        label[np.isin(g.gait_id.to_numpy(), list(cal_ids))] = "calibration"
        frames.append(pd.DataFrame({
            "material": m, "model": model.name, "gait_id": g.gait_id.to_numpy(),
            "split": label.astype(str), "direction": g.direction.to_numpy(),
            "thrust_n": g.thrust_n.to_numpy(float), "power_w": g.power_w.to_numpy(float),
            "thrust_pred_n": pred[:, 0], "power_pred_w": pred[:, 1],
            "thrust_lo_n": lo[:, 0], "thrust_hi_n": hi[:, 0], "power_lo_w": lo[:, 1], "power_hi_w": hi[:, 1],
            "inside": model.validity.inside(x),
        }))
        notes.append(f"{m}/{model.name}: {model.validity.describe()}"
                     + ("" if model.calibrated else "; no prediction intervals: " + "; ".join(absence(model.card))))
    return (pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()), notes
