"""finbench train / evaluate / interpolate through the real command group: outputs, refusals, nothing overwritten."""

from __future__ import annotations

import json
import shutil
import time

import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.models import FAMILIES
from analysis.models.evaluate import evaluate, ranking, to_markdown, to_text
from bench.cli import main
from domain.tables import GRID_POINTS


@pytest.fixture(scope="module")
def cheap_models(tmp_path_factory, dataset_dir):
    """linear + quartic trained by the CLI (fast: closed-form fits)."""
    out = tmp_path_factory.mktemp("cli_models")
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "linear,quartic", "-o", str(out), "-q"])
    assert res.exit_code == 0, res.output
    assert "holdout 978, train" in res.output and "linear.json" in res.output
    assert "MAE test (" in res.output and "holdout (978)" in res.output  # the figures say what and on how many
    return out


def test_train_refuses_to_overwrite(cheap_models, dataset_dir):
    card = cheap_models / "pdms-1-10" / "linear.json"
    before = card.read_bytes()
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "linear", "-o", str(cheap_models)])
    assert res.exit_code != 0 and "pass --force" in res.output
    assert card.read_bytes() == before


def test_train_rejects_unknown_family_and_material(dataset_dir, tmp_path):
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "gru", "-o", str(tmp_path / "m")])
    assert res.exit_code != 0 and "unknown model family 'gru'; known families: linear, quartic" in res.output
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-m", "rigid", "-o", str(tmp_path / "m")])
    assert res.exit_code != 0 and "no gaits of material 'rigid'" in res.output
    assert not (tmp_path / "m").exists()


def test_evaluate_table_has_test_and_holdout_rows(trained, dataset_dir, tmp_path):
    res = CliRunner().invoke(main, ["evaluate", str(trained["dir"]), str(dataset_dir), "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    table = pd.read_csv(tmp_path / "evaluation.csv")
    assert len(table) == 2 * len(FAMILIES)
    assert set(table.split) == {"test", "holdout"} and set(table.family) == set(FAMILIES)
    held = table[table.split == "holdout"]
    assert (held.gaits == 978).all()
    assert ((table.thrust_vs_noise - table.thrust_mae_n / table.thrust_noise_n).abs() < 1e-9).all()
    assert (table.batch_gaits_per_s > 0).all() and table.thrust_mae_truth_n.notna().all()
    md = (tmp_path / "evaluation.md").read_text()
    assert md.startswith("| material | family | split |") and md.count("| holdout |") == len(FAMILIES)
    assert "ranking by thrust error (holdout)" in res.output and "holdout" in res.output


def test_evaluate_api_and_rendering(cheap_models, dataset_dir):
    table = evaluate(cheap_models, dataset_dir, time.perf_counter)
    assert ranking(table, "test") == ["quartic", "linear"]
    assert "thrust_vs_noise" in to_text(table).splitlines()[0]
    assert to_markdown(table).count("\n") == len(table) + 2


def test_evaluate_refuses_a_wrong_version_card(cheap_models, dataset_dir, tmp_path):
    bad = tmp_path / "models"
    shutil.copytree(cheap_models, bad)
    card = bad / "pdms-1-10" / "quartic.json"
    d = json.loads(card.read_text())
    d["format_version"] = 99
    card.write_text(json.dumps(d))
    res = CliRunner().invoke(main, ["evaluate", str(bad), str(dataset_dir), "-o", str(tmp_path / "rep")])
    assert res.exit_code != 0
    assert "quartic.json: model format version 99" in res.output and "finbench train" in res.output
    assert not (tmp_path / "rep" / "evaluation.csv").exists()


def test_interpolate_grid(cheap_models, tmp_path):
    out = tmp_path / "grid.parquet"
    res = CliRunner().invoke(main, ["interpolate", str(cheap_models), "-f", "quartic", "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert "448,448 gaits" in res.output and "435,600" in res.output
    g = pd.read_parquet(out)
    assert len(g) == GRID_POINTS == 448_448
    assert {"thrust_n", "power_w", "figure_of_merit", "figure_of_merit_tip", "attainable"} <= set(g.columns)
    row = g.iloc[1000]
    assert row.figure_of_merit == pytest.approx(row.thrust_n / row.power_w, rel=1e-5) or row.power_w <= 0
    assert g.attainable.sum() < len(g)


def test_interpolate_refuses_corrupted_weights_and_keeps_old_grid(cheap_models, tmp_path):
    bad = tmp_path / "models"
    shutil.copytree(cheap_models, bad)
    w = bad / "pdms-1-10" / "quartic.pt"
    w.write_bytes(w.read_bytes()[:-20])
    out = tmp_path / "grid.parquet"
    out.write_bytes(b"old grid")
    res = CliRunner().invoke(main, ["interpolate", str(bad), "-f", "quartic", "-o", str(out), "--force"])
    assert res.exit_code != 0 and "quartic.pt: weights corrupted" in res.output
    assert out.read_bytes() == b"old grid"
    res = CliRunner().invoke(main, ["interpolate", str(bad), "-f", "lstm", "-o", str(out), "--force"])
    assert res.exit_code != 0 and "no lstm model" in res.output
