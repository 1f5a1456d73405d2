"""Shared fixtures for the forward-model tests: a synthetic dataset and every family trained briefly on it (once)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from analysis.models import FAMILIES
from analysis.models.artifacts import save_model
from analysis.models.data import MaterialData, load_material
from analysis.models.training import TrainSettings, train
from tests.analysis.synthetic_dataset import write_synthetic_dataset

MATERIAL = "pdms-1-10"
#: short budgets keep the suite fast; the real defaults are the registry rows' (analysis.models.families)
TEST_EPOCHS = {"mlp": 150, "cnn": 40, "dnn": 120, "lstm": 50}
#: the 5-member DNN ensemble of the uncertainty tests (trained once, through the CLI)
ENSEMBLE_EPOCHS = 60


@pytest.fixture(scope="session")
def dataset_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A synthetic PDMS 1:10 dataset: the paper's 864 gaits forward and backward, 20 phase bins."""
    return write_synthetic_dataset(tmp_path_factory.mktemp("dataset"), material=MATERIAL, seed=3, bins=20)


@pytest.fixture(scope="session")
def data(dataset_dir: Path) -> MaterialData:
    """The dataset's only material, loaded."""
    return load_material(dataset_dir)


@pytest.fixture(scope="session")
def trained(data: MaterialData, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Every family trained with a short budget and saved under one MODELS directory (intervals calibrated on a
    random split, so the holdout stays whole for the tests that use it; the default holdout scheme and the
    leave-one-plane-out folds are tested on their own)."""
    models_dir = tmp_path_factory.mktemp("models")
    out: dict[str, Any] = {"dir": models_dir, "models": {}, "reports": {}, "cards": {}}
    for family in FAMILIES:
        settings = TrainSettings(seed=0, max_epochs=TEST_EPOCHS.get(family), patience=40, cal_scheme="random")
        model, report = train(data, family, settings, progress=False)
        out["models"][family] = model
        out["reports"][family] = report
        out["cards"][family] = save_model(model, data, report, models_dir)
    return out



@pytest.fixture(scope="session")
def ensemble_run(dataset_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """`finbench train --family dnn --ensemble 5` (short budget, random calibration split) into its own MODELS."""
    from click.testing import CliRunner

    from bench.cli import main

    models_dir = tmp_path_factory.mktemp("ensemble_models")
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "dnn", "--ensemble", "5", "--max-epochs",
                                    str(ENSEMBLE_EPOCHS), "--patience", "40", "--calibration", "random",
                                    "-o", str(models_dir), "-q"])
    assert res.exit_code == 0, res.output
    return {"dir": models_dir, "output": res.output, "card": models_dir / MATERIAL / "dnn-ens5.json"}
