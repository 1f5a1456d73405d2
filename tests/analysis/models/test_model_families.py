"""Each family learns the synthetic fin (beats a constant; richer beats linear); the LSTM histories and inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from analysis.kinematics import commanded_angles
from analysis.models import FAMILIES, build
from analysis.models.base import ANGLE_SCALE_DEG, CommandedSeries
from analysis.models.polynomial import exponents
from analysis.models.training import mae, resample_histories


def _constant_mae(data, split_mask, train_mask) -> np.ndarray:
    mean = data.y[train_mask].mean(axis=0)
    return np.abs(data.y[split_mask] - mean).mean(axis=0)


@pytest.mark.parametrize("family", FAMILIES)
def test_family_beats_a_constant(family, trained, data):
    split = data.split()
    m = mae(trained["models"][family], data.x[split.test], data.y[split.test])
    const = _constant_mae(data, split.test, split.train)
    # a constant is off by ~0.3 N and ~1.7 W here. A linear model cannot flip thrust's sign with direction (an
    # interaction), so it only edges past the constant on thrust; every richer family must be 3x better on both.
    factor = (0.95, 0.5) if family == "linear" else (1 / 3, 1 / 3)
    assert m["thrust_mae_n"] < const[0] * factor[0], (family, m, const)
    assert m["power_mae_w"] < const[1] * factor[1], (family, m, const)


@pytest.mark.parametrize("family", [f for f in FAMILIES if f != "linear"])
def test_richer_families_beat_linear(family, trained):
    lin = trained["reports"]["linear"]["metrics"]
    rich = trained["reports"][family]["metrics"]
    for split in ("test", "holdout"):
        assert rich[split]["thrust_mae_n"] < lin[split]["thrust_mae_n"], (family, split)
        assert rich[split]["power_mae_w"] < lin[split]["power_mae_w"], (family, split)


def test_best_family_reaches_the_noise_floor(trained, data):
    # acceptance: the best model's holdout thrust error within 3x the cycle-to-cycle noise floor
    split = data.split()
    floor = data.noise[split.holdout, 0].mean()
    best = min(trained["reports"][f]["metrics"]["holdout"]["thrust_mae_n"] for f in FAMILIES)
    assert best < 3 * floor, (best, floor)


def test_lstm_history_mean_is_the_cycle_value(trained, data):
    lstm = trained["models"]["lstm"]
    x = torch.as_tensor(data.x[:64], dtype=torch.float32)
    with torch.inference_mode():
        hist, mean = lstm.history(x), lstm(x)
    assert hist.shape == (64, lstm.steps, 2)
    assert torch.allclose(hist.mean(dim=1), mean, atol=1e-5)


def test_lstm_learns_the_history_shape(trained, data):
    lstm = trained["models"]["lstm"]
    split = data.split()
    test = np.flatnonzero(split.test)
    idx = test[np.argsort(-np.abs(data.y[test, 0]))[:40]]  # the strongest gaits: the largest swings in a cycle

    target = resample_histories(data.histories[idx], lstm.steps)
    with torch.inference_mode():
        pred = lstm.history(torch.as_tensor(data.x[idx], dtype=torch.float32)).numpy()
    err = np.abs(pred - target)[:, :, 0].mean()
    flat = np.abs(target[:, :, 0] - target[:, :, 0].mean(axis=1, keepdims=True)).mean()
    assert err < 0.5 * flat, (err, flat)  # much better than predicting the cycle mean at every phase


def test_commanded_series_matches_analysis_kinematics():
    steps = 16
    series = CommandedSeries(steps)
    gaits = np.array([[1.5, 40.0, 32.0, -22.5, 0], [1.0, 15.0, 55.0, 45.0, 1], [2.0, 55.0, 0.0, 0.0, 0]])
    with torch.inference_mode():
        got = series(torch.as_tensor(gaits, dtype=torch.float32)).numpy() * ANGLE_SCALE_DEG
    phase = (np.arange(steps) + 0.5) / steps
    s, p = commanded_angles(gaits[:, 1:2], gaits[:, 2:3], gaits[:, 3:4], gaits[:, 4:5], phase[None, :])
    np.testing.assert_allclose(got[:, :, 0], s, atol=1e-4)
    np.testing.assert_allclose(got[:, :, 1], p, atol=1e-4)


def test_polynomial_terms():
    # 5 inputs, total degree <= 4, direction (binary) at most power 1: C(8,4) + C(7,3) = 70 + 35 = 105 monomials
    assert len(exponents(4)) == 105
    assert len(exponents(1)) == 6
    assert exponents(4)[0].tolist() == [0, 0, 0, 0, 0]


def test_unknown_family_is_refused():
    with pytest.raises(ValueError, match="unknown model family 'gru'"):
        build("gru")
