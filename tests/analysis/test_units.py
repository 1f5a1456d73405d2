"""Counts to units: every channel of the channel table lands on a Signals field, with its tare where it has one."""

from __future__ import annotations

import dataclasses

import numpy as np

from analysis.cycle_stats import Signals
from analysis.units import to_signals
from domain.channels import CHANNELS
from domain.recording.reader import read_recording
from tests.analysis.recording_factory import write_gait


def test_every_channel_has_its_signal_field() -> None:
    fields = {f.name for f in dataclasses.fields(Signals)}
    assert {c.signal for c in CHANNELS} <= fields


def test_a_recording_converts_every_channel_with_the_tare_on_the_load_axes(tmp_path) -> None:
    rec = read_recording(write_gait(tmp_path))
    sig = to_signals(rec)
    raw = to_signals(rec, use_tare=False)
    for c in CHANNELS:
        v = getattr(sig, c.signal)
        assert len(v) == len(rec.index) and np.all(np.isfinite(v))
        if not c.tare:
            assert np.array_equal(v, getattr(raw, c.signal))
