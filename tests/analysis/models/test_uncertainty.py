"""Validity domain, ensembles and calibrated intervals (issue 16): what the inverse search relies on.

A forward-only model puts backward gaits outside; gaits below the smallest trained pitch are outside; the interior
of the trained grid (cell centres, the paper's holdout) is inside. Ensemble members differ and their one batched
call equals the per-member loop. predict_sigma's 90 % interval covers ~90 % of exchangeable gaits. A format-1 card
loads with validity unknown and refuses intervals with a retrain message. `finbench train --ensemble 5` then
`finbench evaluate` prints coverage.
"""

from __future__ import annotations

import itertools
import json
import shutil
import warnings

import numpy as np
import pytest
import torch
from click.testing import CliRunner

from analysis.models.artifacts import find_cards, load_model, model_paths, resolve_name, save_model
from analysis.models.calibration import Z90, UncalibratedError, conformal_quantile
from analysis.models.data import load_material
from analysis.models.ensemble import Ensemble, batched_members, parse_name
from analysis.models.predict import ForwardModel, ModelCardWarning, gaits_array
from analysis.models.training import TrainSettings, train, train_ensemble
from analysis.models.validity import Validity, build_validity
from bench.cli import main
from domain.tables import LOWER, PAPER_GRID, UPPER, paper_table
from tests.analysis.models.conftest import TEST_EPOCHS
from tests.analysis.synthetic_dataset import write_synthetic_dataset

COLS = ("frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg")


def _linear(tmp_path, name, **dataset_kw) -> ForwardModel:
    """A linear model (closed form: instant) trained and saved on a synthetic dataset; loaded back."""
    ds = write_synthetic_dataset(tmp_path / name, material="rigid", seed=5, bins=8, **dataset_kw)
    data = load_material(ds)
    model, report = train(data, "linear", TrainSettings(), progress=False)
    return ForwardModel.load(save_model(model, data, report, tmp_path / f"{name}-models"))


def _cell_centres(levels: dict[str, list[float]], direction: int = 0) -> np.ndarray:
    mids = [np.convolve(np.sort(levels[c]), [0.5, 0.5], "valid") for c in COLS]
    return np.array([(*p, direction) for p in itertools.product(*mids)], np.float32)


# --- validity domain --------------------------------------------------------------------------------------------


def test_forward_only_model_puts_backward_gaits_outside(tmp_path):
    fm = _linear(tmp_path, "fwd", directions=(0,))
    v = fm.validity
    assert v.known and v.directions == (0,)
    fwd, bwd = gaits_array(paper_table((0,))), gaits_array(paper_table((1,)))
    assert v.inside(fwd).all()  # every gait of the table, holdout included
    assert not v.inside(bwd).any()
    assert np.isinf(v.distance(bwd)).all()
    assert fm.card["validity"]["directions"] == [0]


def test_gaits_below_the_trained_pitch_are_outside(tmp_path):
    table = paper_table((0, 1))
    fm = _linear(tmp_path, "pitch", gaits=table[table.pitch_amplitude_deg >= 15])
    v = fm.validity
    assert v.ranges[0][2].tolist() == [15.0, 55.0]
    low = np.array([[1.5, 32.5, p, -22.5, d] for p in (0.0, 5.0, 14.0) for d in (0, 1)], np.float32)
    assert not v.inside(low).any()
    ok = np.array([[1.5, 32.5, p, -22.5, d] for p in (15.0, 20.0, 32.0, 55.0) for d in (0, 1)], np.float32)
    assert v.inside(ok).all()
    assert not v.inside(np.array([[2.5, 32.5, 32.0, -22.5, 0]], np.float32)).any()  # above the trained frequency


def test_interior_of_the_trained_grid_is_inside(trained, data):
    fm = ForwardModel.load(trained["cards"]["dnn"])
    v = fm.validity
    split = data.split(cal_fraction=0.15)
    trained_levels = {c: np.unique(data.gaits.loc[split.train, c]).tolist() for c in COLS}
    for d in (0, 1):
        assert v.inside(_cell_centres(trained_levels, d)).all()  # the trained grid's cell centres
        assert v.inside(_cell_centres({c: list(PAPER_GRID[c]) for c in COLS}, d)).all()  # the paper table's
    assert v.inside(data.x[split.holdout]).all()  # the holdout lies between trained planes
    card_nn = fm.card["validity"]["training_nn_quantiles"]
    assert 0 < card_nn["0.5"] <= card_nn["1"] < v.threshold


def test_a_hole_in_the_data_is_outside():
    """Inside the trained ranges but far from any gait: a table without its large-stroke, large-pitch quadrant."""
    t = paper_table((0,))
    keep = ~((t.stroke_amplitude_deg >= 32.5) & (t.pitch_amplitude_deg >= 32))
    v = Validity.from_card({"validity": build_validity(gaits_array(t[keep]).astype(float))})
    corner = np.array([[f, 55.0, 55.0, o, 0] for f in (0.75, 1.5, 2.0) for o in (-22.5, 45.0)], np.float32)
    assert v.in_ranges(corner).all() and not v.inside(corner).any()
    edge = np.array([[1.5, 55.0, 15.0, 0.0, 0], [1.5, 25.0, 25.0, 0.0, 0]], np.float32)
    assert v.inside(edge).all()


def test_the_cell_index_gives_exactly_the_definition():
    """`inside` reads the distance rule from a cell index of the box (fast, for the search's small batches); it
    must agree with the definition (ranges, then a tree query) everywhere: random gaits in and around the box,
    both directions, gaits on the threshold's edge, an untrained direction, and a scattered small data set whose
    threshold is smaller than a cell."""
    rng = np.random.default_rng(3)
    t = paper_table((0,))
    keep = ~((t.stroke_amplitude_deg >= 32.5) & (t.pitch_amplitude_deg >= 32))
    scattered = gaits_array(t.sample(40, random_state=1)).astype(float)
    for points in (gaits_array(t[keep]).astype(float), scattered):
        v = Validity.from_card({"validity": build_validity(points)})
        lo, hi = LOWER - 0.1 * (UPPER - LOWER), UPPER + 0.1 * (UPPER - LOWER)
        g = np.c_[lo + rng.random((20000, 4)) * (hi - lo), rng.integers(0, 3, 20000)]
        # points at the threshold's edge: a training gait moved by the threshold (+- a little) in a random direction
        step = rng.normal(size=(4000, 4))
        step *= (v.threshold * rng.uniform(0.98, 1.02, 4000) / np.linalg.norm(step, axis=1))[:, None]
        base = points[rng.integers(0, len(points), 4000)]
        edge = np.c_[base[:, :4] + step * (UPPER - LOWER), np.zeros(4000)]
        for gaits in (g, edge):
            got, want = v.inside(gaits), v.inside_reference(gaits)
            assert got.dtype == bool and np.array_equal(got, want)
        assert 0 < v.inside(edge).mean() < 1  # the edge set does straddle the threshold


def test_validity_is_evaluated_from_the_card_alone(trained, data):
    card = json.loads(trained["cards"]["quartic"].read_text())
    v = Validity.from_card(card)
    split = data.split(cal_fraction=0.15)
    # a training gait is at distance 0; its nearest neighbour's distance is what the card's quantiles describe
    np.testing.assert_allclose(v.distance(data.x[split.train][:50]), 0.0, atol=1e-6)
    d = v.distance(data.x[split.test])
    assert (d > 0).all() and (d <= v.threshold).all()


# --- ensembles --------------------------------------------------------------------------------------------------


def test_ensemble_members_differ_and_the_batched_call_equals_the_loop(ensemble_run, data):
    fm = ForwardModel.load(ensemble_run["card"])
    assert fm.members == 5 and fm.batched == "baddbmm" and fm.name == "dnn-ens5" and fm.family == "dnn"
    assert fm.card["ensemble"]["seeds"] == [0, 1, 2, 3, 4]
    x = gaits_array(data.gaits.iloc[::7])
    t = torch.from_numpy(x)
    with torch.inference_mode():
        loop = torch.stack([m(t) for m in fm.net.members]).numpy()  # each member's own module forward
    batched = fm._member_outputs(t).numpy()
    np.testing.assert_allclose(batched, loop, rtol=1e-5, atol=1e-5)
    spread = loop.std(axis=0)
    assert (spread > 1e-6).mean() > 0.99  # the members are different models
    w = [m.net[0].weight for m in fm.net.members]
    assert not any(torch.equal(w[0], wi) for wi in w[1:])
    mu, sigma = fm.predict_sigma(x)
    np.testing.assert_allclose(mu, loop.mean(axis=0), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(fm.predict(x), mu, rtol=1e-6, atol=1e-6)
    cal = fm.calibration
    np.testing.assert_allclose(sigma, (spread + cal.beta) * cal.q90 / Z90, rtol=1e-4, atol=1e-6)


@pytest.mark.parametrize("family,vmapped", [("cnn", "vmap"), ("lstm", "loop")])
def test_other_families_batch_with_vmap_or_loop(data, family, vmapped):
    ens, _ = train_ensemble(data, family, 2, TrainSettings(max_epochs=1, cal_scheme="none"), progress=False)
    x = torch.from_numpy(gaits_array(data.gaits.iloc[:40]))
    with torch.inference_mode():
        want = torch.stack([m(x) for m in ens.members]).numpy()
    for use_vmap, how in ((True, vmapped), (False, "loop")):  # vmap where it batches the module (slower: loop)
        fn, got = batched_members(ens, dense=False, use_vmap=use_vmap)
        assert got == how
        with torch.inference_mode():
            np.testing.assert_allclose(fn(x).numpy(), want, rtol=1e-5, atol=1e-5)


def test_ensemble_files_and_names(ensemble_run, trained, tmp_path):
    assert parse_name("dnn-ens5") == ("dnn", 5) and parse_name("dnn") == ("dnn", None)
    assert parse_name("dnn-ens") == ("dnn", 0) and parse_name("my-ens1") == ("my-ens1", None)
    models = ensemble_run["dir"]
    assert [p.stem for p in find_cards(models)] == ["dnn-ens5"]
    # no dnn.json here: 'dnn' and 'dnn-ens' find the ensemble
    assert resolve_name(models, "pdms-1-10", "dnn") == "dnn-ens5" == resolve_name(models, "pdms-1-10", "dnn-ens")
    assert ForwardModel.load(models, "pdms-1-10", "dnn").members == 5
    # with both, 'dnn' is the single model and the ensemble sorts after it
    both = tmp_path / "both"
    shutil.copytree(models, both)
    for p in (trained["cards"]["dnn"], trained["cards"]["dnn"].with_suffix(".pt")):
        shutil.copy(p, both / "pdms-1-10" / p.name)
    assert ForwardModel.load(both, "pdms-1-10", "dnn").members == 1
    assert [p.stem for p in find_cards(both)] == ["dnn", "dnn-ens5"]
    net, card = load_model(model_paths(both, "pdms-1-10", "dnn-ens5")[1])
    assert isinstance(net, Ensemble) and len(net) == 5 and card["name"] == "dnn-ens5"
    state = torch.load(both / "pdms-1-10" / "dnn-ens5.pt", weights_only=True)
    assert all(isinstance(v, torch.Tensor) for v in state.values()) and "members.4.net.0.weight" in state


# --- calibrated intervals ---------------------------------------------------------------------------------------


def test_predict_sigma_interval_covers_about_90_percent(ensemble_run, trained, data):
    """Random calibration split (these fixtures): the test split is exchangeable with it, so ~90 % coverage (loose
    band, fixed seeds: 112 test gaits, 112 calibration gaits)."""
    split = data.split(cal_fraction=0.15)
    x, y = data.x[split.test].astype(np.float32), data.y[split.test]
    for fm in (ForwardModel.load(ensemble_run["card"]), ForwardModel.load(trained["cards"]["lstm"])):
        mu, sigma = fm.predict_sigma(x)
        assert mu.dtype == sigma.dtype == np.float32 and sigma.shape == (len(x), 2) and (sigma > 0).all()
        lo, hi = fm.interval(x, 0.9)
        np.testing.assert_allclose(lo, mu - Z90 * sigma, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(hi, mu + Z90 * sigma, rtol=1e-4, atol=1e-5)
        cover = ((y >= lo) & (y <= hi)).mean(axis=0)
        assert ((cover > 0.8) & (cover < 0.98)).all(), (fm.name, cover)
        lo50, hi50 = fm.interval(x, 0.5)
        assert ((hi50 - lo50) < (hi - lo)).all()
    # a single model's sigma is constant: q90 / 1.645
    lstm = ForwardModel.load(trained["cards"]["lstm"])
    _, s = lstm.predict_sigma(x)
    np.testing.assert_allclose(s, np.broadcast_to(lstm.calibration.q90 / Z90, s.shape), rtol=1e-6)
    one_mu, one_sigma = lstm.predict_sigma(x[0])
    assert one_mu.shape == one_sigma.shape == (2,)


def test_plane_folds_calibrate_for_the_holdout(data):
    """The fallback calibration (no holdout): leave-one-plane-out folds (one interior level per input with >= 4
    levels), the model trained on every training gait (the split of a card without intervals), the holdout covered
    at least ~90 %
    (on this smooth synthetic fin with a short budget it is conservative, ~98 %), by intervals that still say
    something (much narrower than the spread of the targets)."""
    assert TrainSettings().cal_scheme == "holdout"  # the default (test_calibration_holdout.py)
    s = TrainSettings(seed=0, max_epochs=TEST_EPOCHS["dnn"], patience=40, cal_scheme="planes")
    split = data.split(cal_fraction=0.15, cal_scheme="planes")
    assert not split.cal.any() and split.counts() == data.split().counts()
    folds = data.plane_folds(split)
    assert [c for (c, _), _ in folds] == list(COLS[:3])  # offset: three trained levels, too few for a fold
    for (c, level), mask in folds:
        assert mask.any() and not (mask & ~split.train).any()
        trained = np.unique(data.gaits.loc[split.train, c])
        assert trained[0] < level < trained[-1]  # an interior level: the trained ranges stay
    # the level whose removal leaves the smallest gap (pitch: 32 and 38 both leave 32 -> 55 or 15 -> 38 = 23 deg)
    chosen = {c: v for (c, v), _ in folds}
    assert chosen["frequency_hz"] == 1.75 and chosen["stroke_amplitude_deg"] == 40.0
    assert chosen["pitch_amplitude_deg"] in (32.0, 38.0)
    model, report = train(data, "dnn", s, progress=False)
    cal = report["calibration"]
    assert cal["split"] == "planes" and [f["input"] for f in cal["folds"]] == list(COLS[:3])
    assert cal["gaits"] == sum(int(m.sum()) for _, m in folds) and cal["method"] == "absolute"
    assert report["split"]["train"] == data.split().counts()["train"]
    fm = ForwardModel(model, {**report, "family": "dnn", "material": data.material, "calibration": cal,
                              "validity": report["validity"], "format_version": 2})
    lo, hi = fm.interval(data.x[split.holdout].astype(np.float32))
    y = data.y[split.holdout]
    cover = ((y >= lo) & (y <= hi)).mean(axis=0)
    assert (cover > 0.85).all() and cover[0] < 0.995, cover
    assert ((hi - lo).mean(axis=0) < 0.5 * y.std(axis=0)).all()


def test_conformal_quantile_is_the_split_conformal_rank():
    s = np.arange(1, 20, dtype=float)  # n = 19: the 90 % quantile is the ceil(0.9 * 20) = 18th smallest
    assert conformal_quantile(s, 0.9) == 18.0
    assert conformal_quantile(s[:5], 0.9) == np.inf  # too few scores for 90 %
    assert conformal_quantile(s, 0.5) == 10.0


def test_ensembles_need_a_trained_family(data):
    with pytest.raises(ValueError, match="closed form"):
        train_ensemble(data, "linear", 3, progress=False)


# --- old cards --------------------------------------------------------------------------------------------------


def test_a_format_1_card_loads_with_unknown_validity_and_no_intervals(trained, tmp_path):
    src = trained["cards"]["dnn"]
    (tmp_path / "pdms-1-10").mkdir()
    for p in (src, src.with_suffix(".pt")):
        shutil.copy(p, tmp_path / "pdms-1-10" / p.name)
    card = tmp_path / "pdms-1-10" / "dnn.json"
    d = json.loads(card.read_text())
    for key in ("name", "ensemble", "validity", "calibration", "card_sha256"):
        d.pop(key)
    d["format_version"] = 1
    card.write_text(json.dumps(d))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fm = ForwardModel.load(tmp_path, "pdms-1-10", "dnn")
    said = [str(w.message) for w in caught if issubclass(w.category, ModelCardWarning)]
    assert len(said) == 2 and "no validity domain; every gait counts as inside" in said[0]
    assert "no prediction intervals (card format 1 has no calibration)" in said[1]
    v = fm.validity
    assert not v.known and v.threshold == np.inf and v.directions == (0, 1)
    bwd = gaits_array(paper_table((1,)))
    assert v.inside(bwd).all() and np.isnan(v.distance(bwd)).all()
    assert fm.predict(bwd).shape == (864, 2)
    assert not fm.calibrated
    mu, sigma = fm.predict_sigma(bwd)  # the search's call: sigma 0, the mean trusted as before intervals
    np.testing.assert_array_equal(mu, fm.predict(bwd))
    assert sigma.shape == (864, 2) and not sigma.any()
    with pytest.raises(UncalibratedError, match="dnn.json: no prediction intervals .* retrain with `finbench train`"):
        fm.interval(bwd)  # the analyst's call: refused
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a current card warns about nothing
        ForwardModel.load(trained["cards"]["dnn"])


# --- the CLI ----------------------------------------------------------------------------------------------------


def test_train_ensemble_then_evaluate_prints_coverage(ensemble_run, dataset_dir, tmp_path):
    out = ensemble_run["output"]
    assert "calibration 112 (random)" in out and "dnn-ens5" in out
    res = CliRunner().invoke(main, ["evaluate", str(ensemble_run["dir"]), str(dataset_dir), "-o", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert "90 % prediction intervals" in res.output and "thrust_cover90" in res.output
    lines = [ln for ln in res.output.splitlines() if ln.startswith("pdms-1-10  dnn-ens5") and "%" in ln]
    assert len(lines) == 2  # test and holdout
    import pandas as pd

    table = pd.read_csv(tmp_path / "evaluation.csv")
    assert table.thrust_cover90.between(0.5, 1.0).all() and table.power_cover90.between(0.5, 1.0).all()
    assert table.thrust_spearman.notna().all() and (table.thrust_width90_n > 0).all()


def test_train_refuses_a_one_member_ensemble_and_closed_form_only(dataset_dir, tmp_path):
    for args, msg in ((["-f", "dnn", "--ensemble", "1"], "at least 2 members"),
                      (["-f", "linear,quartic", "--ensemble", "3"], "fitted in closed form")):
        res = CliRunner().invoke(main, ["train", str(dataset_dir), *args, "-o", str(tmp_path / "m")])
        assert res.exit_code != 0 and msg in res.output, res.output
    assert not (tmp_path / "m").exists()
