"""Small MODELS directories for the CLI tests of --risk/--max-spread/--max-power: a linear model trained with no
calibration (sigma 0, the reviewer's `m1`: no intervals) and one with a random calibration split (intervals)."""

from __future__ import annotations

from pathlib import Path

from analysis.models.artifacts import save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from tests.analysis.synthetic_dataset import write_synthetic_dataset

MATERIAL = "pdms-1-10"


def linear_models(root: Path) -> dict[str, Path]:
    """{'none': MODELS without intervals, 'random': MODELS with intervals}, each holding pdms-1-10/linear."""
    data = load_material(write_synthetic_dataset(root / "ds", material=MATERIAL, seed=4, bins=10))
    out = {}
    for cal in ("none", "random"):
        model, report = train(data, "linear", TrainSettings(seed=0, cal_scheme=cal), progress=False)
        save_model(model, data, report, root / f"models-{cal}")
        out[cal] = root / f"models-{cal}"
    return out
