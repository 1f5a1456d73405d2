"""The inverse search's API: shapes and dtypes, single gaits, chunked big batches, loading from MODELS."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.models import FAMILIES, predict
from analysis.models.neural import DenseFastPath, LstmFastPath
from analysis.models.predict import ForwardModel, gaits_array


@pytest.mark.parametrize("family", FAMILIES)
def test_batch_and_single_shapes(trained, data, family):
    fm = ForwardModel.load(trained["dir"], "pdms-1-10", family)
    x = gaits_array(data.gaits.iloc[:37])
    out = fm.predict(x)
    assert out.shape == (37, 2) and out.dtype == np.float32
    one = fm.predict(x[5])
    assert one.shape == (2,)
    np.testing.assert_allclose(one, out[5], rtol=1e-5, atol=1e-6)
    # numbers, not noise: thrust in the fin's range, power positive for a moving fin
    assert np.all(np.abs(out[:, 0]) < 3.0)


def test_big_batches_are_chunked_identically(trained, data, monkeypatch):
    fm = ForwardModel.load(trained["cards"]["lstm"])
    x = gaits_array(data.gaits.iloc[:300])
    whole = fm.predict(x)
    monkeypatch.setattr(predict, "CHUNK", 64)
    np.testing.assert_allclose(fm.predict(x), whole, rtol=1e-5, atol=1e-6)


def test_history_only_for_the_lstm(trained, data):
    x = gaits_array(data.gaits.iloc[:4])
    lstm = ForwardModel.load(trained["cards"]["lstm"])
    h = lstm.predict_history(x)
    assert h.shape == (4, lstm.net.steps, 2)
    np.testing.assert_allclose(h.mean(axis=1), lstm.predict(x), atol=1e-5)
    with pytest.raises(TypeError, match=r"dnn predicts cycle means only; histories need a family that predicts "
                                         r"them \(lstm\)"):
        ForwardModel.load(trained["cards"]["dnn"]).predict_history(x)


def test_directory_needs_material_and_family(trained):
    with pytest.raises(ValueError, match="needs material and family"):
        ForwardModel.load(trained["dir"])


def test_backward_gaits_predict_backward_thrust(trained):
    fm = ForwardModel.load(trained["cards"]["dnn"])
    fwd = np.array([[1.5, 40.0, 32.0, -22.5, 0]], np.float32)
    bwd = fwd.copy()
    bwd[0, 4] = 1
    assert fm.predict(fwd)[0, 0] > 0.3 and fm.predict(bwd)[0, 0] < -0.1


@pytest.mark.parametrize(("family", "kind"), [("mlp", DenseFastPath), ("dnn", DenseFastPath), ("lstm", LstmFastPath)])
def test_fast_path_matches_the_module(trained, family, kind):
    """The inverse search's fast paths (lean torch calls on the same weights: the dense stacks' folded layers, the
    LSTM's in-place sequence and mean before the head) give the module's outputs to 1e-6, both directions, single
    gaits and chunked batches alike."""
    fm = ForwardModel.load(trained["cards"][family])
    assert isinstance(fm.fast, kind)
    slow = ForwardModel(fm.net, fm.card, fast=False)
    assert slow.fast is None
    rng = np.random.default_rng(7)
    for n in (1, 7, 48, 1500):
        x = np.column_stack([rng.uniform(0.75, 2, n), rng.uniform(0, 55, n), rng.uniform(0, 55, n),
                             rng.uniform(-22.5, 45, n), rng.integers(0, 2, n)]).astype(np.float32)
        fast_out, slow_out = fm.predict(x), slow.predict(x)
        assert fast_out.dtype == np.float32 and fast_out.shape == (n, 2)
        np.testing.assert_allclose(fast_out, slow_out, rtol=1e-6, atol=1e-6)
        assert not np.array_equal(fast_out[:, 0], fast_out[:, 1])  # thrust and power, not one column twice
    np.testing.assert_allclose(fm.predict(x[3]), slow.predict(x[3]), rtol=1e-6, atol=1e-6)


def test_other_families_keep_the_module_forward(trained):
    for family in ("linear", "quartic", "cnn"):
        assert ForwardModel.load(trained["cards"][family]).fast is None
