"""train / evaluate / interpolate refuse what a user can get wrong: one line naming the problem and the fix, a
non-zero exit, nothing written or overwritten (a small forward-only dataset, cheap closed-form models)."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from bench.cli import main
from domain.gait import GAIT_COLUMNS
from tests.analysis.synthetic_dataset import write_synthetic_dataset
from tests.cli_refusal import one_error as one_line_refusal

MATERIAL = "pdms-1-10"
GRID = {"frequency_hz": (1.0, 1.5, 2.0), "stroke_amplitude_deg": (15.0, 32.5, 55.0),
        "pitch_amplitude_deg": (0.0, 15.0, 32.0, 55.0), "stroke_pitch_offset_deg": (-22.5, 0.0, 45.0),
        "direction": (0,)}


def small_dataset(out: Path, n: int, seed: int = 1, grid: dict | None = None) -> Path:
    """The first `n` forward gaits of a 108-gait grid (20 of the first 60 in the paper's holdout)."""
    rows = list(itertools.product(*((grid or GRID)[c] for c in GAIT_COLUMNS)))[:n]
    g = pd.DataFrame(rows, columns=list(GAIT_COLUMNS)).astype({"direction": "int8"})
    return write_synthetic_dataset(out, material=MATERIAL, seed=seed, directions=(0,), bins=8, gaits=g)


def run(*args: str):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict[str, Path]:
    """A 60-gait forward-only dataset and linear + quartic models trained on it by the CLI."""
    root = tmp_path_factory.mktemp("small")
    ds = small_dataset(root / "ds", 60)
    res = run("train", ds, "-f", "linear,quartic", "-o", root / "models", "-q")
    assert res.exit_code == 0, res.output
    return {"root": root, "ds": ds, "models": root / "models"}


# --- interpolate -o ---------------------------------------------------------------------------------------------


def test_interpolate_refuses_an_existing_output_and_a_non_parquet_name(small, tmp_path):
    keep = tmp_path / "campaign.toml"
    keep.write_text("[campaign]\n")
    line = one_line_refusal(run("interpolate", small["models"], "-f", "linear", "-o", keep))
    assert "written as Parquet" in line and ".parquet" in line
    assert keep.read_text() == "[campaign]\n"
    line = one_line_refusal(run("interpolate", small["models"], "-f", "linear", "-o", tmp_path / "g.csv"))
    assert "written as Parquet" in line and not (tmp_path / "g.csv").exists()
    grid = tmp_path / "g.parquet"
    grid.write_bytes(b"an older grid")
    line = one_line_refusal(run("interpolate", small["models"], "-f", "linear", "-o", grid))
    assert "already exists" in line and "--force" in line and "another -o" in line
    assert grid.read_bytes() == b"an older grid"
    res = run("interpolate", small["models"], "-f", "linear", "-o", grid, "--force")
    assert res.exit_code == 0, res.output
    assert len(pd.read_parquet(grid)) > 0


def test_interpolate_refuses_an_output_inside_a_dataset_or_campaign(small, tmp_path):
    campaign = tmp_path / "campaign"  # the grid was written into them, exit 0
    campaign.mkdir()
    (campaign / "journal.jsonl").write_text("{}\n")
    for where, kind in ((small["ds"], "dataset"), (campaign, "campaign")):
        out = where / "grid.parquet"
        line = one_line_refusal(run("interpolate", small["models"], "-f", "linear", "-o", out))
        assert line == (f"Error: {out} is inside the {kind} directory {where}: -o writes nothing there (nothing was "
                        "written); give a path outside it")
        assert not out.exists()


def test_interpolate_refuses_a_direction_the_models_never_saw(small, tmp_path):
    for direction in ("backward", "both"):
        out = tmp_path / f"{direction}.parquet"
        line = one_line_refusal(run("interpolate", small["models"], "-f", "linear", "-o", out,
                                    "--direction", direction))
        assert "trained on forward gaits only" in line and "backward" in line
        assert "record backward twins" in line and "docs/campaign.md" in line
        assert not out.exists()


# --- train / evaluate options and too few gaits -----------------------------------------------------------------


@pytest.mark.parametrize("args", [["--threads", "0"], ["--max-epochs", "0"], ["--max-epochs", "-5"],
                                  ["--patience", "-1"]])
def test_train_refuses_out_of_range_numbers(small, tmp_path, args):
    out = tmp_path / "m"
    res = run("train", small["ds"], "-f", "dnn", "-o", out, *args)
    assert res.exit_code == 2 and "Traceback" not in res.output and "is not in the range" in res.output
    assert not out.exists()


@pytest.mark.parametrize("seed", ["99999999999999999999", "-1"])
def test_train_refuses_a_seed_out_of_range(tmp_path, seed):
    ds = small_dataset(tmp_path / "ds", 60)  # 1e20 was torch's traceback (Overflow when unpacking long long)
    out = tmp_path / "m"
    line = one_line_refusal(run("train", ds, "-f", "linear", "-o", out, "-q", "--seed", seed))
    assert line == f"Error: Invalid value for '--seed': {seed} is not in the range 0<=x<=9223372036854775807."
    assert not out.exists()


def test_train_refuses_a_nan_calibration_fraction(tmp_path):
    ds = small_dataset(tmp_path / "ds", 60)  # FloatRange let nan through: 'cannot convert float NaN to integer'
    out = tmp_path / "m"
    line = one_line_refusal(run("train", ds, "-f", "linear", "-o", out, "-q", "--calibration", "random",
                                "--calibration-fraction", "nan"))
    assert line == "Error: Invalid value for '--calibration-fraction': nan is not a number; give a share in 0.01..0.9"
    assert not out.exists()


def test_evaluate_refuses_zero_threads(small, tmp_path):
    res = run("evaluate", small["models"], small["ds"], "-o", tmp_path / "e", "--threads", "0")
    assert res.exit_code == 2 and "is not in the range 1<=x<=256" in res.output and "set_num_threads" not in res.output
    assert not (tmp_path / "e").exists()


@pytest.mark.parametrize("command", ["train", "evaluate", "interpolate"])
def test_more_than_256_threads_are_refused(small, tmp_path, command):
    out = tmp_path / ("g.parquet" if command == "interpolate" else "o")  # interpolate --threads 1e8: segfault
    args = {"train": [small["ds"], "-f", "linear", "-o", out], "evaluate": [small["models"], small["ds"], "-o", out],
            "interpolate": [small["models"], "-f", "linear", "-o", out]}[command]
    line = one_line_refusal(run(command, *args, "--threads", "257"))
    assert line == "Error: Invalid value for '--threads': 257 is not in the range 1<=x<=256."
    assert not out.exists()


def test_train_refuses_too_few_gaits_for_a_split(tmp_path):
    ds = small_dataset(tmp_path / "ds2", 2)
    out = tmp_path / "m"
    line = one_line_refusal(run("train", ds, "-f", "linear", "-o", out))
    assert "2 usable gaits" in line and "needs at least one of each" in line and "at least 4 gaits" in line
    assert "record more gaits" in line and "--no-holdout" in line
    line = one_line_refusal(run("train", ds, "-f", "linear", "-o", out, "--no-holdout"))
    assert "0 validation and 0 test gaits" in line and "--no-holdout" not in line
    assert not out.exists()


# --- evaluate: the dataset's own errors, and where the evaluation goes -------------------------------------------


def _damaged(ds: Path, tmp: Path, how: str) -> Path:
    import json
    import shutil

    out = tmp / how.replace(" ", "_")
    shutil.copytree(ds, out)
    if how == "gaits deleted":
        (out / "gaits.parquet").unlink()
    elif how == "gaits truncated":
        (out / "gaits.parquet").write_bytes((ds / "gaits.parquet").read_bytes()[:300])
    elif how == "meta missing":
        (out / "meta.json").unlink()
    elif how == "meta broken":
        (out / "meta.json").write_text("{")
    elif how == "format 2":
        meta = json.loads((out / "meta.json").read_text())
        meta["format_version"] = 2
        (out / "meta.json").write_text(json.dumps(meta))
    elif how == "a campaign":
        for p in out.iterdir():
            p.unlink()
        (out / "journal.jsonl").write_text("")
    return out


@pytest.mark.parametrize(("how", "said"), [
    ("gaits deleted", "gaits.parquet: not found"), ("gaits truncated", "gaits.parquet: changed"),
    ("meta missing", "no meta.json"), ("meta broken", "corrupt meta.json"), ("format 2", "dataset format 2"),
    ("a campaign", "a campaign directory, not a dataset")])
def test_evaluate_says_what_is_wrong_with_the_dataset(small, tmp_path, how, said):
    ds = _damaged(small["ds"], tmp_path, how)
    line = one_line_refusal(run("evaluate", small["models"], ds, "-o", tmp_path / "e"))
    assert said in line and "holds none of the materials" not in line
    assert not (tmp_path / "e").exists()


def test_evaluate_still_skips_a_material_the_dataset_lacks(small, tmp_path):
    other = write_synthetic_dataset(tmp_path / "rigid", material="rigid", seed=2, directions=(0,), bins=8,
                                    gaits=pd.read_parquet(small["ds"] / "gaits.parquet"))
    line = one_line_refusal(run("evaluate", small["models"], other, "-o", tmp_path / "e"))
    assert "holds none of the materials of the models" in line


def test_evaluate_refuses_a_campaign_or_dataset_as_output(small, tmp_path):
    camp = tmp_path / "campaign"
    camp.mkdir()
    (camp / "journal.jsonl").write_text("{}\n")
    line = one_line_refusal(run("evaluate", small["models"], small["ds"], "-o", camp))
    assert "a campaign directory" in line and "elsewhere" in line
    assert sorted(p.name for p in camp.iterdir()) == ["journal.jsonl"]
    before = sorted(p.name for p in small["ds"].iterdir())
    line = one_line_refusal(run("evaluate", small["models"], small["ds"], "-o", small["ds"]))
    assert "a dataset" in line and sorted(p.name for p in small["ds"].iterdir()) == before


def test_evaluate_refuses_to_overwrite_an_evaluation_without_force(small, tmp_path):
    out = tmp_path / "e"
    res = run("evaluate", small["models"], small["ds"], "-o", out)
    assert res.exit_code == 0, res.output
    (out / "evaluation.md").write_text("my notes")
    line = one_line_refusal(run("evaluate", small["models"], small["ds"], "-o", out))
    assert "evaluation.md: an evaluation is already there" in line and "--force" in line
    assert (out / "evaluation.md").read_text() == "my notes"
    res = run("evaluate", small["models"], small["ds"], "-o", out, "--force")
    assert res.exit_code == 0, res.output
    assert (out / "evaluation.md").read_text().startswith("| material |")


# --- too few calibration gaits: no infinite intervals, and the card says why ----------------------------------


def test_train_refuses_a_random_calibration_too_small_for_90_percent(small, tmp_path):
    out = tmp_path / "m"
    line = one_line_refusal(run("train", small["ds"], "-f", "dnn", "--ensemble", "3", "--calibration", "random",
                                "--max-epochs", "2", "-o", out, "-q"))
    assert "--calibration random: the random calibration split holds 6 gaits" in line
    assert "a 90 % interval needs at least 9" in line and "--calibration-fraction 0.22" in line
    assert "--calibration none" in line
    assert not out.exists()


def test_default_calibration_too_small_saves_no_intervals_and_says_why(small, tmp_path):
    import json
    import math

    from analysis.models.predict import ForwardModel

    out = tmp_path / "m"
    res = run("train", small["ds"], "-f", "linear", "-o", out, "-q")
    assert res.exit_code == 0, res.output
    said = [ln for ln in res.output.splitlines() if "no prediction intervals" in ln]
    assert len(said) == 1 and "3 calibration gaits; a 90 % interval needs at least 9" in said[0], res.output
    text = (out / MATERIAL / "linear.json").read_text()
    assert "Infinity" not in text
    cal = json.loads(text)["calibration"]
    assert cal["method"] == "none" and cal["gaits"] == 3 and cal["needed"] == 9 and "needs at least 9" in cal["reason"]
    fm = ForwardModel.load(out, MATERIAL, "linear")
    assert not fm.calibrated and "a 90 % interval needs at least 9" in fm.notes[0]
    assert "--calibration none" not in fm.notes[0]
    mu, sigma = fm.predict_sigma(np.array([[1.5, 30.0, 20.0, 0.0, 0.0]], np.float32))
    assert math.isfinite(float(mu[0, 0])) and not sigma.any()
    res = run("evaluate", out, small["ds"])
    assert res.exit_code == 0, res.output
    assert "(retrain)" not in res.output and "--calibration none" not in res.output
    assert "no model with prediction intervals:" in res.output and "needs at least 9" in res.output


def test_no_plane_folds_says_too_few_levels_not_calibration_none(tmp_path):
    """Bug: a calibration that fell back and found no fold left `calibration: null`, and every later message said
    the model was trained with --calibration none (which nobody passed) or asked to retrain (which gives the same)."""
    grid = {**GRID, "pitch_amplitude_deg": (0.0, 15.0, 32.0)}  # no input has 4 levels: no leave-one-plane-out fold
    ds = small_dataset(tmp_path / "ds", 81, grid=grid)
    out = tmp_path / "m"
    res = run("train", ds, "-f", "linear", "-o", out, "-q")
    assert res.exit_code == 0, res.output
    assert "no prediction intervals: no input has 4 trained levels for a leave-one-plane-out fold" in res.output
    res = run("evaluate", out, ds)
    assert res.exit_code == 0, res.output
    assert "--calibration none" not in res.output and "(retrain)" not in res.output
    assert "no intervals (no input has 4 trained levels" in (out / "evaluation.md").read_text()


def test_older_cards_without_usable_calibration_name_the_real_reason(small, tmp_path):
    import json
    import shutil

    from analysis.models.predict import ForwardModel

    shutil.copytree(small["models"], tmp_path / "m")
    card = tmp_path / "m" / MATERIAL / "linear.json"
    d = json.loads(card.read_text())
    d["calibration"] = None  # what a fallback with no fold wrote before (format 2, no card checksum)
    d["training"]["cal_scheme"] = "planes"
    d["format_version"] = 2
    del d["card_sha256"]
    card.write_text(json.dumps(d))
    note = ForwardModel.load(card).notes[0]
    assert "too few gaits or trained levels for a calibration" in note and "--calibration none" not in note
    d["training"]["cal_scheme"] = "none"  # the user did pass --calibration none
    card.write_text(json.dumps(d))
    assert "(--calibration none)" in ForwardModel.load(card).notes[0]


def test_an_older_card_with_an_infinite_90_quantile_has_no_intervals(small, tmp_path):
    import json
    import shutil

    from analysis.models.calibration import fit_calibration
    from analysis.models.predict import ForwardModel

    shutil.copytree(small["models"], tmp_path / "m")
    card = tmp_path / "m" / MATERIAL / "linear.json"
    d = json.loads(card.read_text())
    y = np.ones((5, 2))
    d["calibration"] = fit_calibration(y, y * 0.9, None, {"split": "random"})  # 5 scores: q90 infinite
    assert d["calibration"]["targets"]["thrust_n"]["q"]["0.9"] == np.inf
    d["format_version"] = 2  # written before the card checksum
    del d["card_sha256"]
    card.write_text(json.dumps(d))
    fm = ForwardModel.load(card)
    assert not fm.calibrated and "its calibration holds 5 gaits, a 90 % interval needs at least 9" in fm.notes[0]


# --- damaged cards ----------------------------------------------------------------------------------------------


def _edit(d: dict, how: str) -> None:
    if how == "q missing":
        d["calibration"] = {"version": 1, "method": "absolute", "gaits": 20, "targets": {
            t: {"beta": 0.0, "q": {"0.5": 0.1}, "scores_f32_b64": ""} for t in ("thrust_n", "power_w")}}
    elif how == "calibration yes":
        d["calibration"] = "yes"
    elif how == "calibration removed":
        del d["calibration"]
    elif how == "validity removed":
        del d["validity"]
    elif how == "validity yes":
        d["validity"] = "yes"
    elif how == "validity points broken":
        d["validity"]["per_direction"]["0"]["points_f32_b64"] = "not base64!"
    elif how == "validity directions wrong":
        d["validity"]["directions"] = ["forward"]


DAMAGE = {"q missing": "`calibration.targets.thrust_n.q` must hold the 90 % quantile",
          "calibration yes": "`calibration` is not a section", "calibration removed": "no `calibration` section",
          "validity removed": "no `validity` section", "validity yes": "`validity` is not a section",
          "validity points broken": "points_f32_b64", "validity directions wrong": "`validity.directions`"}


@pytest.mark.parametrize("how", list(DAMAGE))
def test_a_damaged_card_is_refused_everywhere_in_one_line(small, tmp_path, how):
    import json
    import shutil

    from analysis.models.artifacts import ModelLoadError, seal_card
    from analysis.models.predict import ForwardModel

    models = tmp_path / "m"
    shutil.copytree(small["models"], models)
    card = models / MATERIAL / "linear.json"
    d = json.loads(card.read_text())
    _edit(d, how)
    card.write_text(json.dumps(seal_card(d)))  # written so, its checksum matching (an edit is refused before that)
    with pytest.raises(ModelLoadError, match="linear.json: model card is damaged: .*retrain it \\(finbench train"):
        ForwardModel.load(card)
    for args in (["evaluate", models, small["ds"], "-o", tmp_path / "e", "-f", "linear"],
                 ["interpolate", models, "-f", "linear", "-o", tmp_path / "g.parquet"],
                 ["inverse", models, "--material", MATERIAL, "--family", "linear", "--target", "0.05",
                  "--current", "1.5,30,20,0"]):
        line = one_line_refusal(run(*args))
        assert "linear.json: model card is damaged" in line and DAMAGE[how] in line, (args[0], line)
        assert "retrain it (finbench train DATASET -f linear -o MODELS --force)" in line
    assert not (tmp_path / "e").exists() and not (tmp_path / "g.parquet").exists()


def test_a_format_1_card_without_validity_still_loads(small, tmp_path):
    import json
    import shutil
    import warnings

    from analysis.models.predict import ForwardModel

    shutil.copytree(small["models"], tmp_path / "m")
    card = tmp_path / "m" / MATERIAL / "linear.json"
    d = json.loads(card.read_text())
    for key in ("name", "ensemble", "validity", "calibration", "card_sha256"):
        d.pop(key)
    d["format_version"] = 1
    card.write_text(json.dumps(d))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fm = ForwardModel.load(card)
    assert not fm.validity.known and not fm.calibrated
    line = one_line_refusal(run("interpolate", tmp_path / "m", "-f", "linear", "-o", tmp_path / "g.parquet",
                                "--direction", "backward"))
    assert "trained on forward gaits only" in line  # format 1: the card's dataset directions
