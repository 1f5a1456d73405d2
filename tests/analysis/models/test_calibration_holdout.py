"""The default calibration: split conformal on a seeded half of the paper's holdout (twins together), never trained
on, coverage reported on the other half only; the leave-one-plane-out folds where there is no holdout."""

from __future__ import annotations

import json

import numpy as np
from click.testing import CliRunner

from analysis.models.artifacts import save_model
from analysis.models.calibration import Calibration, fit_calibration
from analysis.models.data import CAL_FRACTIONS
from analysis.models.evaluate import calibration_gaits, evaluate
from analysis.models.predict import ForwardModel
from analysis.models.training import HOLDOUT_CAL_MIN, TrainSettings, resolve_calibration, train
from bench.cli import main


def test_holdout_calibration_is_half_the_holdout_with_twins_together(data):
    plain = data.split()
    sp = data.split(cal_fraction=None, cal_scheme="holdout")
    assert CAL_FRACTIONS["holdout"] == 0.5
    # training, validation and test are those of a card without intervals: the calibration costs no training gait
    for part in ("holdout", "test", "val", "train"):
        np.testing.assert_array_equal(getattr(sp, part), getattr(plain, part))
    assert sp.cal.any() and not (sp.cal & ~sp.holdout).any()  # only holdout gaits calibrate
    assert not (sp.cal & sp.evaluation).any() and ((sp.cal | sp.evaluation) == sp.holdout).all()
    groups = data.twin_groups()
    cal_groups, eval_groups = set(groups[sp.cal]), set(groups[sp.evaluation])
    assert not cal_groups & eval_groups  # a gait and its backward twin never on both sides
    assert len(cal_groups) == round(0.5 * len(set(groups[sp.holdout])))  # 489 twin groups -> 244 (banker's round)
    assert sp.cal.sum() == 2 * len(cal_groups)  # this dataset has every gait forward and backward
    # seeded: the same draw for the same seed, another for another; the fraction is that of the twin groups
    np.testing.assert_array_equal(sp.cal, data.split(cal_fraction=0.5, cal_scheme="holdout").cal)
    other = data.split(split_seed=1, cal_fraction=0.5, cal_scheme="holdout")
    assert not np.array_equal(other.cal, sp.cal) and other.cal.sum() == sp.cal.sum()
    three = data.split(cal_fraction=0.3, cal_scheme="holdout")
    assert len(set(groups[three.cal])) == round(0.3 * 489)


def test_split_conformal_covers_90_percent_of_exchangeable_gaits(data):
    """A synthetic exchangeable case through the real split and calibration code: errors (s + b) z with z iid over
    the holdout's twin groups, so calibration and evaluation gaits are exchangeable; over 60 seeded halves the
    evaluation coverage averages ~90 % (the conformal guarantee, >= 0.9, and at most 0.9 + 1/(n+1)), each within
    the sampling spread of ~2 %. A calibration whose errors are twice those of the evaluation gaits (not
    exchangeable) over-covers: the check can fail."""
    rng = np.random.default_rng(5)
    groups = data.twin_groups()
    z = rng.standard_normal((groups.max() + 1, 2))[groups]  # twins share their error (the worst case)
    spread = rng.lognormal(-3.0, 0.5, size=(len(groups), 2))
    mu = data.y + (spread + np.median(spread, axis=0)) * z
    covers, skewed = [], []
    for seed in range(60):
        sp = data.split(split_seed=seed, cal_fraction=0.5, cal_scheme="holdout")
        for scale, out in ((1.0, covers), (2.0, skewed)):
            y_cal = data.y[sp.cal]
            mu_cal = y_cal + scale * (mu[sp.cal] - y_cal)
            c = Calibration.from_card({"calibration": fit_calibration(y_cal, mu_cal, spread[sp.cal], {})})
            half = c.q(0.9) * (spread[sp.evaluation] + c.beta)
            out.append((np.abs(data.y[sp.evaluation] - mu[sp.evaluation]) <= half).mean(axis=0))
    covers, skewed = np.array(covers), np.array(skewed)
    assert (np.abs(covers.mean(axis=0) - 0.9) < 0.012).all(), covers.mean(axis=0)
    assert (np.abs(covers - 0.9) < 0.08).all() and (covers.std(axis=0) < 0.04).all()
    assert (skewed.mean(axis=0) > 0.97).all()


def test_training_calibrates_on_the_holdout_and_evaluate_reports_the_rest(data, tmp_path):
    model, report = train(data, "linear", TrainSettings(seed=0), progress=False)
    cal = report["calibration"]
    sp = data.split(cal_fraction=0.5, cal_scheme="holdout")
    assert report["settings"]["cal_scheme"] == "holdout" and report["settings"]["cal_fraction"] == 0.5
    assert cal["split"] == "holdout" and cal["gaits"] == sp.cal.sum() == len(cal["gait_ids"])
    assert cal["evaluation_gaits"] == sp.evaluation.sum() and "fallback" not in cal
    assert set(cal["gait_ids"]) == set(data.gaits.gait_id[sp.cal])
    assert report["split"]["train"] == data.split().counts()["train"]  # the same training gaits as without intervals
    assert report["metrics"]["evaluation"]["n"] == sp.evaluation.sum()
    path = save_model(model, data, report, tmp_path / "models")
    fm = ForwardModel.load(path)
    np.testing.assert_array_equal(calibration_gaits(fm.card, data), sp.cal)
    table = evaluate(tmp_path / "models", data.root, lambda: 0.0)
    held = table[table.split == "holdout"].iloc[0]
    assert held.gaits == sp.evaluation.sum() and f"less its {sp.cal.sum()} calibration gaits" in held.note
    lo, hi = fm.interval(data.x[sp.evaluation].astype(np.float32))
    y = data.y[sp.evaluation]
    assert held.thrust_cover90 == ((y[:, 0] >= lo[:, 0]) & (y[:, 0] <= hi[:, 0])).mean()  # on those gaits only


def test_cards_calibrated_otherwise_still_evaluate_on_the_whole_holdout(data, tmp_path):
    """Cards of the earlier schemes (random split, planes folds: no stored gait ids) still load and evaluate: their
    calibration gaits are recomputed from the card and lie outside the holdout, so the holdout row keeps every
    holdout gait."""
    for scheme in ("random", "planes"):
        model, report = train(data, "linear", TrainSettings(cal_scheme=scheme), progress=False)
        path = save_model(model, data, report, tmp_path / scheme)
        fm = ForwardModel.load(path)
        assert fm.calibrated and "gait_ids" not in fm.card["calibration"]
        cal = calibration_gaits(fm.card, data)
        assert not (cal & data.split().holdout).any()
        assert cal.sum() == (fm.calibration.gaits if scheme == "random" else 0)  # planes: the folds are trained on
        table = evaluate(tmp_path / scheme, data.root, lambda: 0.0)
        assert table[table.split == "holdout"].gaits.iloc[0] == data.split().holdout.sum() == 978


def test_without_a_holdout_the_folds_calibrate(data):
    s, split, why = resolve_calibration(data, TrainSettings(holdout=False).resolved("linear"))
    assert s.cal_scheme == "planes" and not split.cal.any() and "--no-holdout" in why
    # a holdout too small for two parts of HOLDOUT_CAL_MIN gaits: folds too
    s, _, why = resolve_calibration(data, TrainSettings(cal_fraction=0.01).resolved("linear"))
    assert s.cal_scheme == "planes" and f"fewer than {HOLDOUT_CAL_MIN}" in why
    _, report = train(data, "linear", TrainSettings(holdout=False), progress=False)
    cal = report["calibration"]
    assert cal["split"] == "planes" and cal["requested"] == "holdout" and cal["folds"]
    assert report["settings"]["cal_scheme"] == "planes"


def test_cli_train_says_how_it_calibrates(dataset_dir, tmp_path):
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "linear", "-o", str(tmp_path / "m")])
    assert res.exit_code == 0, res.output
    assert "calibration 488 of the holdout's gaits (twins together), 490 left to evaluate the intervals" in res.output
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "linear", "--no-holdout", "-o",
                                    str(tmp_path / "n")])
    assert res.exit_code == 0 and "leave-one-plane-out folds instead" in res.output, res.output
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "linear", "--calibration", "random",
                                    "--calibration-fraction", "0.7", "-o", str(tmp_path / "r")])
    assert res.exit_code != 0 and "at most 0.5" in res.output and not (tmp_path / "r").exists()
    card = json.loads((tmp_path / "m" / "pdms-1-10" / "linear.json").read_text())
    assert card["calibration"]["split"] == "holdout" and card["training"]["cal_scheme"] == "holdout"


def test_a_calibration_card_is_standard_json_when_a_level_needs_more_gaits_than_it_has() -> None:
    """12 calibration gaits: the 90 % quantile exists (rank ceil(0.9 x 13) = 12 of 12), the 95 % one
    does not (ceil(0.95 x 13) = 13 > 12); the card writes it as null, so strict JSON readers take the card, and the
    loaded calibration is the same."""
    import json

    rng = np.random.default_rng(3)
    y, mu = rng.normal(size=(12, 2)), rng.normal(size=(12, 2))
    cal = fit_calibration(y, mu, np.abs(rng.normal(size=(12, 2))) + 0.1, {})
    for t in cal["targets"].values():
        assert t["q"]["0.95"] is None and np.isfinite(t["q"]["0.9"])
    text = json.dumps({"calibration": cal}, allow_nan=False)  # raises on Infinity / NaN
    loaded = Calibration.from_card(json.loads(text))
    assert loaded is not None and np.isfinite(loaded.q90).all()
