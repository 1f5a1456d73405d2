"""Bit flips on disk are noticed: a recording, gaits.parquet, histories.parquet and a model's weights, each flipped
one bit at a time (seeded), are refused with one line or read back identical; never a traceback, never silently
changed. Bounded here (FLIPS each); `make reliability` runs 1,000 each (tests/reliability/test_integrity.py)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

from analysis.dataset import DatasetError, extract_all, read_table, write_dataset
from analysis.extract import Settings
from analysis.models.artifacts import ModelLoadError, load_model, save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from domain.recording.reader import RecordingError
from tests.analysis.bitflips import FlipResult, flip_file, frames_same, recording_content, state_same
from tests.analysis.recording_factory import write_gait
from tests.analysis.synthetic_dataset import write_synthetic_dataset

FLIPS = int(os.environ.get("FINBENCH_FLIPS", "100"))


def _check(result: FlipResult) -> None:
    assert result.flips == FLIPS
    assert not result.tracebacks, result.tracebacks[:5]
    assert not result.silent, result.silent[:5]
    assert not result.multiline, result.multiline[:3]
    assert result.detected + result.identical == FLIPS
    assert result.detected > 0  # the flips reach the data (a test that cannot fail would pass with none)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("gaits")
    for i, stroke in enumerate((20.0, 30.0, 40.0)):
        write_gait(d, gait_id=f"g{i:04d}_f1.500_s{stroke:.0f}_p20_o22.5_fwd", stroke=stroke, cycles=8, seed=i)
    return d


@pytest.fixture(scope="module")
def dataset(recordings: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    paths = sorted(recordings.glob("*.mcap"))
    rows, report = extract_all(paths, Settings(bins=20), workers=1)
    assert report.gaits == 3
    out = tmp_path_factory.mktemp("ds") / "ds"
    write_dataset(out, rows, paths, Settings(bins=20), "test")
    return out


def test_recording_flips_are_detected_or_harmless(recordings: Path) -> None:
    _check(flip_file(sorted(recordings.glob("*.mcap"))[0], recording_content, lambda a, b: a == b, RecordingError,
                     FLIPS, 1, "recording"))


@pytest.mark.parametrize("table", ["gaits", "histories"])
def test_dataset_table_flips_are_detected_or_harmless(dataset: Path, table: str) -> None:
    _check(flip_file(dataset / f"{table}.parquet", lambda p: read_table(dataset, table), frames_same, DatasetError,
                     FLIPS, 2, f"{table}.parquet"))


def test_model_weights_flips_are_detected_or_harmless(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    data = load_material(write_synthetic_dataset(tmp_path / "ds", material="pdms-1-10", seed=3, bins=20))
    model, report = train(data, "mlp", TrainSettings(seed=0, max_epochs=2, patience=2, cal_scheme="random"),
                          progress=False)
    card = save_model(model, data, report, tmp_path / "models")
    _check(flip_file(card.with_suffix(".pt"), lambda p: load_model(card)[0].state_dict(), state_same,
                     ModelLoadError, FLIPS, 3, "weights"))
