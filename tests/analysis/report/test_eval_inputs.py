"""The report reuses MODELS/evaluation.csv only while its inputs are unchanged (issue 20, item 7): a model retrained
since, another dataset or an evaluation of some families only means the report evaluates afresh."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import torch

from analysis.models.artifacts import save_model, seal_card
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from analysis.report import eval_inputs
from analysis.report.tables import evaluation_table
from tests.analysis.synthetic_dataset import write_synthetic_dataset


def test_a_stale_evaluation_is_not_reused(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    ds = write_synthetic_dataset(tmp_path / "ds", material="pdms-1-10", seed=3, bins=20)
    data = load_material(ds)
    models = tmp_path / "models"
    model, report = train(data, "linear", TrainSettings(seed=0), progress=False)
    card = save_model(model, data, report, models)
    fake = pd.DataFrame([{"material": "pdms-1-10", "family": "linear", "split": "test", "gaits": 1,
                          "thrust_mae_n": 123.0, "note": ""}])
    fake.to_csv(models / "evaluation.csv", index=False)
    assert "no evaluation.inputs.json" in str(eval_inputs.stale_reason(models, ds))
    assert evaluation_table(models, ds)["thrust_mae_n"].iloc[0] != 123.0  # evaluated afresh, not the stale CSV
    eval_inputs.write(models, eval_inputs.fingerprint(models, ds))
    assert eval_inputs.stale_reason(models, ds) is None
    assert evaluation_table(models, ds)["thrust_mae_n"].iloc[0] == 123.0  # matching inputs: reused
    d = json.loads(card.read_text())
    d["metrics"]["retrained"] = True  # a card written again (retrained with --force)
    card.write_text(json.dumps(seal_card(d)))
    assert "models changed since" in str(eval_inputs.stale_reason(models, ds))
    assert evaluation_table(models, ds)["thrust_mae_n"].iloc[0] != 123.0
    eval_inputs.write(models, eval_inputs.fingerprint(models, ds, ("linear",)))
    assert "covers only linear" in str(eval_inputs.stale_reason(models, ds))
