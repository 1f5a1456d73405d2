"""Training is deterministic for a seed, keeps the holdout out, stops early, and the dataset reader checks its input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import torch

from analysis.dataset import DatasetError
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, resample_histories, train
from domain.checksum import sha256_of


def _same_weights(a: torch.nn.Module, b: torch.nn.Module) -> bool:
    sa, sb = a.state_dict(), b.state_dict()
    return sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)


@pytest.mark.parametrize("family,epochs", [("dnn", 15), ("lstm", 3), ("cnn", 3)])
def test_same_seed_same_weights(data, family, epochs):
    s = TrainSettings(seed=7, max_epochs=epochs)
    a, ra = train(data, family, s, progress=False)
    b, rb = train(data, family, s, progress=False)
    c, _ = train(data, family, TrainSettings(seed=8, max_epochs=epochs), progress=False)
    assert _same_weights(a, b)
    assert ra["metrics"] == rb["metrics"]
    assert not _same_weights(a, c)


def test_split_is_disjoint_and_keeps_the_holdout_out(data):
    sp = data.split()
    parts = np.stack([sp.holdout, sp.test, sp.val, sp.train]).astype(int)
    assert (parts.sum(axis=0) == 1).all()  # every gait in exactly one part
    held = data.gaits[sp.holdout]
    assert len(held) == 978  # the paper's holdout, forward and backward
    kept = data.gaits[sp.train]
    assert not np.isclose(kept.frequency_hz, 1.25).any() and not (kept.stroke_pitch_offset_deg == 0).any()
    assert not ((kept.stroke_amplitude_deg == 25) | (kept.pitch_amplitude_deg == 25)).any()
    assert sp.counts() == data.split().counts()  # seeded: same split every time
    assert not np.array_equal(sp.test, data.split(split_seed=1).test)
    assert data.split(holdout=False).holdout.sum() == 0


def test_early_stopping_ends_before_max_epochs(data):
    _, report = train(data, "mlp", TrainSettings(max_epochs=400, patience=3, lr=0.05), progress=False)
    assert report["fit"]["epochs_run"] < 400
    assert report["fit"]["best_epoch"] < report["fit"]["epochs_run"]


def test_report_records_settings_and_device(trained):
    r = trained["reports"]["dnn"]
    assert r["settings"]["seed"] == 0 and r["settings"]["threads"] == 1
    assert r["device"] in ("cpu", "cuda")
    assert r["split"]["holdout"] == 978 and r["split"]["train"] > 400


def test_resample_histories_identity_and_interpolation():
    h = np.sin(2 * np.pi * (np.arange(100) + 0.5) / 100)[None, :, None].repeat(2, axis=2)
    assert resample_histories(h, 100) is h
    r = resample_histories(h, 50)
    expect = np.sin(2 * np.pi * (np.arange(50) + 0.5) / 50)
    np.testing.assert_allclose(r[0, :, 0], expect, atol=2e-3)


def test_histories_align_with_gaits(data):
    h = data.histories
    assert h.shape == (len(data.gaits), 20, 2)
    np.testing.assert_allclose(h.mean(axis=1), data.y, atol=1e-9)  # synthetic: history mean is the cycle value


def test_dataset_errors_name_the_file(tmp_path, dataset_dir):
    with pytest.raises(DatasetError, match="gaits.parquet: not found"):
        load_material(tmp_path)
    with pytest.raises(DatasetError, match="no gaits of material 'rigid'"):
        load_material(dataset_dir, "rigid")
    g = pd.read_parquet(dataset_dir / "gaits.parquet").drop(columns=["thrust_std_n"])
    (tmp_path / "bad").mkdir()
    g.to_parquet(tmp_path / "bad" / "gaits.parquet")
    with pytest.raises(DatasetError, match="not a dataset \\(no meta.json\\)"):
        load_material(tmp_path / "bad")
    # a table written so, its checksum recorded: the columns are what is wrong
    meta = json.loads((dataset_dir / "meta.json").read_text())
    meta["tables"] = {"gaits": sha256_of(tmp_path / "bad" / "gaits.parquet")}
    (tmp_path / "bad" / "meta.json").write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="missing columns \\['thrust_std_n'\\]"):
        load_material(tmp_path / "bad")
