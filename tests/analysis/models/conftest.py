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
    """Every family trained with a short budget and saved under one MODELS directory."""
    models_dir = tmp_path_factory.mktemp("models")
    out: dict[str, Any] = {"dir": models_dir, "models": {}, "reports": {}, "cards": {}}
    for family in FAMILIES:
        settings = TrainSettings(seed=0, max_epochs=TEST_EPOCHS.get(family), patience=40)
        model, report = train(data, family, settings, progress=False)
        out["models"][family] = model
        out["reports"][family] = report
        out["cards"][family] = save_model(model, data, report, models_dir)
    return out

