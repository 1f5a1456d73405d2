"""The family registry: a name without a row is refused (API and CLI); a row added here (a tiny neural family) trains
with its row's defaults and runs through the same code as the built-ins; its flags decide what training, prediction
and the inverse search do."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
import torch
from click.testing import CliRunner
from torch import nn

from analysis.dataset import DatasetError
from analysis.inverse import SearchConfig, Selector, Weights
from analysis.inverse.check import random_cases
from analysis.inverse.forward import TorchForward, load_forward_model
from analysis.inverse.risk import constant_sigma
from analysis.models import FAMILIES, REGISTRY, Family, UnknownFamilyError, build, family_names, get_family
from analysis.models.artifacts import ModelLoadError, find_cards, read_card, save_model, seal_card
from analysis.models.base import N_INPUTS, N_OUTPUTS, ForwardNet
from analysis.models.data import MaterialData
from analysis.models.neural import DenseFastPath
from analysis.models.predict import ForwardModel, gaits_array
from analysis.models.training import TrainSettings, train
from bench.cli import main

KNOWN = "known families: linear, quartic, mlp, cnn, dnn, lstm"
TINY_EPOCHS = 6


class TinyHistories(ForwardNet):
    """A tiny neural family for these tests: one hidden layer maps the static values to a whole (steps, 2) history;
    the cycle values are its mean. Its `.net` is a plain Linear/ReLU stack, so DenseFastPath would accept it
    structurally, but the fast path would return the history, not its mean: only its row may say yes."""

    def __init__(self, steps: int = 10, hidden: int = 8) -> None:
        super().__init__()
        self.steps, self.hidden = steps, hidden
        self.net = nn.Sequential(nn.Linear(N_INPUTS, hidden), nn.ReLU(), nn.Linear(hidden, steps * N_OUTPUTS))

    def architecture(self) -> dict[str, int | float | str]:
        return {"steps": self.steps, "hidden": self.hidden}

    def history_normalised(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.net(xn).view(-1, self.steps, N_OUTPUTS)

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.history_normalised(xn, raw).mean(dim=1)

    def history(self, raw: torch.Tensor) -> torch.Tensor:
        return self.history_normalised(self.normalise_x(raw), raw) * self.y_std + self.y_mean


TINY = Family("tiny", TinyHistories, max_epochs=TINY_EPOCHS, lr=1e-2, histories=True, batch_cost=True)


@pytest.fixture
def tiny(monkeypatch):
    """The tiny row registered for one test (removed afterwards)."""
    monkeypatch.setitem(REGISTRY, "tiny", TINY)
    return TINY


def _settings(**kw) -> TrainSettings:
    return TrainSettings(seed=0, patience=10_000, **kw)  # no early stop: the epochs run are the budget


def _no_histories(self: MaterialData) -> np.ndarray:
    raise DatasetError("histories.parquet: missing")


def _same_weights(a: nn.Module, b: nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


# --- a family without a row -------------------------------------------------------------------------------------


def test_a_family_without_a_row_is_refused_naming_the_known_ones(data):
    for call in (lambda: get_family("gru"), lambda: build("gru"), lambda: TrainSettings().resolved("gru"),
                 lambda: train(data, "gru", progress=False),
                 lambda: ForwardModel(build("dnn"), {"family": "gru", "material": "pdms-1-10"})):
        with pytest.raises(UnknownFamilyError, match=f"unknown model family 'gru'; {KNOWN}$"):
            call()
    assert issubclass(UnknownFamilyError, ValueError)


def test_a_trained_family_needs_epochs_and_a_learning_rate():
    with pytest.raises(ValueError, match="'tiny': a trained family needs max_epochs >= 1 and lr > 0, got 0"):
        Family("tiny", TinyHistories)  # no training defaults: refused, never a zero-epoch model
    with pytest.raises(ValueError, match="needs max_epochs >= 1 and lr > 0"):
        Family("tiny", TinyHistories, max_epochs=10)
    with pytest.raises(ValueError, match="a closed-form family takes no max_epochs"):
        Family("tiny", TinyHistories, closed_form=True, max_epochs=10)


def test_the_cli_refuses_an_unknown_family_in_one_line(trained, dataset_dir, tmp_path):
    runs = {
        "train": ["train", str(dataset_dir), "-f", "dnn,gru", "-o", str(tmp_path / "m")],
        "evaluate": ["evaluate", str(trained["dir"]), str(dataset_dir), "-f", "gru", "-o", str(tmp_path / "e")],
        "interpolate": ["interpolate", str(trained["dir"]), "-f", "gru", "-o", str(tmp_path / "g.parquet")],
        "inverse": ["inverse", str(trained["dir"]), "--current", "1.5,30,25,0", "--target", "0.5", "--family", "gru"],
    }
    for name, args in runs.items():
        res = CliRunner().invoke(main, args)
        assert res.exit_code != 0, (name, res.output)
        errors = [line for line in res.output.splitlines() if line.startswith("Error:")]
        assert len(errors) == 1 and f"unknown model family 'gru'; {KNOWN}" in errors[0], (name, res.output)
        assert "Traceback" not in res.output
    assert not any(tmp_path.iterdir())  # nothing written, no zero-epoch model


def test_a_card_of_an_unregistered_family_does_not_load(trained, tmp_path):
    bad = tmp_path / "models"
    shutil.copytree(trained["dir"], bad)
    card = bad / "pdms-1-10" / "dnn.json"
    d = json.loads(card.read_text())
    d["family"] = "gru"
    card.write_text(json.dumps(seal_card(d)))  # a card that matches its checksum (an edit alone is refused before)
    with pytest.raises(ModelLoadError, match="dnn.json: unknown family 'gru' \\(this finbench knows linear, "):
        read_card(card)


# --- the built-in rows --------------------------------------------------------------------------------------------


def test_the_built_in_rows_keep_the_paper_order_and_defaults():
    assert FAMILIES == family_names() == ("linear", "quartic", "mlp", "cnn", "dnn", "lstm")
    defaults = {f: (TrainSettings().resolved(f).max_epochs, TrainSettings().resolved(f).lr) for f in FAMILIES}
    assert defaults == {"linear": (0, 0.0), "quartic": (0, 0.0), "mlp": (1500, 3e-3), "cnn": (800, 2e-3),
                        "dnn": (1500, 2e-3), "lstm": (400, 4e-3)}
    for f in FAMILIES:
        assert build(f).family == f  # the name on the card and the file comes from the row


@pytest.mark.parametrize("family", FAMILIES)
def test_the_built_in_flags_drive_prediction_and_search(family, data):
    row = get_family(family)
    fm = ForwardModel(build(family), {"family": family, "material": "pdms-1-10"})
    x = gaits_array(data.gaits.iloc[:3])
    assert isinstance(fm.fast, DenseFastPath) == row.dense_fast_path
    if row.histories:
        assert fm.predict_history(x).shape[:2] == (3, fm.net.steps)
    else:
        with pytest.raises(TypeError, match="predicts cycle means only"):
            fm.predict_history(x)
    adapter = TorchForward(fm)
    assert adapter.dedupe_batches == row.batch_cost
    assert Selector(adapter, "hooke-jeeves").hj_exploration == ("sequential" if row.batch_cost else "stencil")
    assert (row.batch_cost, row.histories) == {"cnn": (True, False), "lstm": (True, True)}.get(family, (False, False))


# --- a row added in a test ------------------------------------------------------------------------------------------


@pytest.fixture
def tiny_models(tiny, data: MaterialData, tmp_path):
    """The tiny family trained with its row's defaults and saved under MODELS, as `finbench train` does."""
    model, report = train(data, "tiny", _settings(), progress=False)
    save_model(model, data, report, tmp_path)
    return tmp_path, model, report


def test_a_new_row_trains_with_its_defaults_and_loads_like_the_built_ins(tiny_models, data):
    models_dir, model, report = tiny_models
    assert report["settings"]["max_epochs"] == TINY_EPOCHS and report["settings"]["lr"] == 1e-2
    assert report["fit"]["epochs_run"] == TINY_EPOCHS  # its row's budget, not zero
    assert report["metrics"]["test"]["thrust_mae_n"] < 0.5  # it learned something in six epochs
    card = read_card(models_dir / "pdms-1-10" / "tiny.json")
    assert card["family"] == "tiny" and card["architecture"] == {"steps": 10, "hidden": 8}
    assert [p.stem for p in find_cards(models_dir)] == ["tiny"]

    fm = ForwardModel.load(models_dir, "pdms-1-10", "tiny")
    x = gaits_array(data.gaits.iloc[:40])
    out = fm.predict(x)
    assert out.shape == (40, 2) and out.dtype == np.float32
    with torch.inference_mode():
        np.testing.assert_allclose(out, model(torch.from_numpy(x)).numpy(), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(fm.predict(x[3]), out[3], rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(fm.predict_history(x).mean(axis=1), out, atol=1e-5)  # histories: its row says so
    # a Linear stack, but its row says no fast path (which would return the history, not its mean), and the fast
    # path itself refuses a stack whose outputs are not the two z-scored targets (it could not fold them)
    assert fm.fast is None and DenseFastPath.from_net(fm.net) is None


def test_the_histories_flag_decides_the_history_loss(tiny, data, monkeypatch):
    with_histories, _ = train(data, "tiny", _settings(max_epochs=3), progress=False)
    monkeypatch.setitem(REGISTRY, "tiny", dataclasses.replace(TINY, histories=False))
    means_only, _ = train(data, "tiny", _settings(max_epochs=3), progress=False)
    assert not _same_weights(with_histories, means_only)  # same seed: only the history loss differs
    # without the flag the histories are never read: a dataset without histories.parquet still trains
    monkeypatch.setattr(MaterialData, "histories", property(_no_histories))
    again, _ = train(data, "tiny", _settings(max_epochs=3), progress=False)
    assert _same_weights(again, means_only)
    monkeypatch.setitem(REGISTRY, "tiny", TINY)
    with pytest.raises(DatasetError, match="histories.parquet: missing"):
        train(data, "tiny", _settings(max_epochs=3), progress=False)


def test_the_histories_flag_decides_predict_history(tiny_models, data, monkeypatch):
    models_dir = tiny_models[0]
    x = gaits_array(data.gaits.iloc[:4])
    assert ForwardModel.load(models_dir, "pdms-1-10", "tiny").predict_history(x).shape == (4, 10, 2)
    monkeypatch.setitem(REGISTRY, "tiny", dataclasses.replace(TINY, histories=False))
    with pytest.raises(TypeError, match=r"tiny predicts cycle means only; histories need a family that predicts "
                                        r"them \(lstm\)"):
        ForwardModel.load(models_dir, "pdms-1-10", "tiny").predict_history(x)


def test_the_batch_cost_flag_decides_the_search(tiny_models, monkeypatch):
    models_dir = tiny_models[0]
    cases = random_cases(9, 40)
    target = np.full(40, 0.3)  # lockstep: many decisions poll from the same table start (big, repetitive batches)
    hj = SearchConfig(hj_iterations=3)
    out = {}
    for batch_cost in (True, False):
        monkeypatch.setitem(REGISTRY, "tiny", dataclasses.replace(TINY, batch_cost=batch_cost))
        model = load_forward_model(str(models_dir), "pdms-1-10", "tiny")
        assert model.name == "tiny"
        hooke = Selector(model, "hooke-jeeves", config=hj)
        # a model whose sigma follows the gait (an ensemble) needs one call to describe the pick; a single model's
        # sigma is a constant (no call)
        described = int(hooke.model is not hooke.base_model and constant_sigma(model) is None)
        out[batch_cost] = (
            hooke.hj_exploration,
            hooke.select(cases.current[0], 0.3, Weights(*cases.weights[0])).model_calls - described,
            Selector(model, "gps").select_batch(cases.current, target, cases.weights),
        )
    assert out[True][0] == "sequential" and out[False][0] == "stencil"
    assert out[False][1] == 1 + 3  # the stencil: the starts, then one call per iteration
    assert out[True][1] > 2 * out[False][1]  # sequential: one call per exploratory coordinate
    gps_costly, gps_cheap = out[True][2], out[False][2]
    assert gps_costly.evaluations < gps_cheap.evaluations  # duplicate gaits predicted once
    # the same decisions: float32 predictions of a gait differ by rounding with the batch it is computed in
    np.testing.assert_allclose(gps_costly.loss, gps_cheap.loss, rtol=1e-5, atol=1e-6)


def test_the_cli_trains_and_evaluates_a_new_row(tiny, dataset_dir, tmp_path):
    from analysis.cli_models import _family_list

    assert _family_list(None, None, "all") == (*FAMILIES, "tiny")  # type: ignore[arg-type]
    res = CliRunner().invoke(main, ["train", str(dataset_dir), "-f", "tiny", "-o", str(tmp_path / "m"), "-q"])
    assert res.exit_code == 0, res.output
    assert "tiny.json" in res.output
    assert read_card(tmp_path / "m" / "pdms-1-10" / "tiny.json")["training"]["epochs_run"] == TINY_EPOCHS
    res = CliRunner().invoke(main, ["evaluate", str(tmp_path / "m"), str(dataset_dir), "-f", "tiny",
                                    "-o", str(tmp_path / "e")])
    assert res.exit_code == 0, res.output
    assert "| tiny | holdout |" in (tmp_path / "e" / "evaluation.md").read_text()
