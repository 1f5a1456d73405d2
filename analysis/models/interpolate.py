"""The paper's dense interpolation grid (448,448 gaits per material and direction; the paper says 435,600) predicted
by one family, with the figure of merit and the attainable flag, written as Parquet."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.fom import figure_of_merit, tip_speed
from analysis.models.artifacts import ModelLoadError, find_cards, resolve_name
from analysis.models.predict import ForwardModel, gaits_array
from domain.tables import dense_grid

DIRECTION_NAMES = {0: "forward", 1: "backward"}


class UntrainedDirectionError(ValueError):
    """The grid asked for a direction (backward gaits) its model was never trained on; the message says the fix."""


def predict_grid(model: ForwardModel, directions: tuple[int, ...] = (0,)) -> pd.DataFrame:
    """The dense grid for `model`'s material: gait columns, attainable, thrust_n, power_w, figure_of_merit
    (Eq. fom1, v = 1 m/s) and figure_of_merit_tip (Eq. fom4, v = mean tip speed)."""
    grid = pd.concat([dense_grid(d) for d in directions], ignore_index=True)
    pred = model.predict(gaits_array(grid))
    grid["thrust_n"] = pred[:, 0]
    grid["power_w"] = pred[:, 1]
    grid["figure_of_merit"] = figure_of_merit(grid.thrust_n, grid.power_w).astype(np.float32)
    v = tip_speed(grid.stroke_amplitude_deg, grid.frequency_hz)
    grid["figure_of_merit_tip"] = figure_of_merit(grid.thrust_n, grid.power_w, v).astype(np.float32)
    grid.insert(0, "family", model.family)
    grid.insert(0, "material", model.material)
    return grid


def interpolate(models_dir: Path | str, family: str = "lstm", materials: tuple[str, ...] | None = None,
                directions: tuple[int, ...] = (0,)) -> pd.DataFrame:
    """The grid for every material under MODELS (or those named) with `family`'s model (a model name: 'dnn' finds a
    dnn ensemble where there is no single dnn, as ForwardModel.load does)."""
    cards = [p for p in find_cards(models_dir) if (not materials or p.parent.name in materials)
             and p.stem == resolve_name(models_dir, p.parent.name, family)]
    if not cards:
        raise ModelLoadError(f"{models_dir}: no {family} model{' for ' + ', '.join(materials) if materials else ''}; "
                             f"train one with `finbench train DATASET --family {family}`")
    models = [ForwardModel.load(p) for p in cards]
    for m in models:
        trained = m.validity.directions  # a format-1 card: its dataset's directions
        untrained = [d for d in directions if trained and d not in trained]
        if untrained:
            have = " and ".join(DIRECTION_NAMES.get(d, str(d)) for d in trained) or "no"
            want = " and ".join(DIRECTION_NAMES.get(d, str(d)) for d in untrained)
            use = f"use --direction {DIRECTION_NAMES.get(trained[0], 'forward')}, or " if len(trained) == 1 else ""
            raise UntrainedDirectionError(
                f"{m.card.get('_path', m.name)}: the {m.material} {m.name} model was trained on {have} gaits only and "
                f"cannot predict {want} ones; {use}record backward twins (grid.directions = [\"forward\", "
                f"\"backward\"], docs/campaign.md) and retrain")
    return pd.concat([predict_grid(m, directions) for m in models], ignore_index=True)


def write_parquet(table: pd.DataFrame, out: Path | str) -> Path:
    """Write atomically (a partial file renamed into place), so a failure never leaves a half grid behind."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.partial")
    table.to_parquet(tmp, index=False)
    os.replace(tmp, out)
    return out
