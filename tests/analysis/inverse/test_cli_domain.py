"""`finbench inverse` with forward-only models (the README's default campaign): no backward gait, a negative
request refused in one line with the fix, the domain and the interval printed."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from analysis.models.artifacts import save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from bench.cli import main
from tests.analysis.synthetic_dataset import write_synthetic_dataset


@pytest.fixture(scope="module")
def forward_only(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data = load_material(write_synthetic_dataset(tmp_path_factory.mktemp("ds"), seed=4, directions=(0,), bins=10))
    model, report = train(data, "dnn", TrainSettings(seed=0, max_epochs=60, patience=30), progress=False)
    out = tmp_path_factory.mktemp("models")
    save_model(model, data, report, out)
    return out


def _inverse(models: Path, *args: str):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(main, ["inverse", str(models), "--current", "1.5,30,25,0,1", *args])


def test_a_negative_request_on_forward_only_models_is_one_line_naming_the_fix(forward_only: Path) -> None:
    res = _inverse(forward_only, "--target", "-0.5")
    assert res.exit_code != 0
    lines = res.output.strip().splitlines()
    assert len(lines) == 1 and "trained on forward gaits only" in lines[0] and "backward twins" in lines[0]
    assert "docs/campaign.md" in lines[0] and "Traceback" not in res.output


def test_a_positive_request_gets_a_forward_gait_inside_the_domain_with_its_interval(forward_only: Path) -> None:
    res = _inverse(forward_only, "--target", "0.6", "--json")  # from a backward current gait
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    assert out["gait"]["direction"] == 0 and out["inside_domain"] is True
    lo, hi = out["thrust_interval_n"]
    assert lo < out["predicted_thrust_n"] < hi
    text = _inverse(forward_only, "--target", "0.6").output
    assert "inside the models' validity domain (trained directions: forward)" in text and "90 %" in text
