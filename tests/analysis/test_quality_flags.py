"""Each quality flag trips on the case it names and stays quiet on a clean gait."""

from __future__ import annotations

import numpy as np

from analysis.quality import FLAG_NAMES, flags_for

CLEAN = dict(
    samples_lost=0,
    link_errors=0,
    raw_counts=np.full((100, 8), 30000, dtype=np.uint16),
    cycles_used=5,
    cycles_wanted=5,
    cycles_detected=10,
    cycles_requested=10,
    commanded=(30.0, 20.0),
    measured=(29.5, 19.8),
    thrust_mean=0.8,
    thrust_std=0.01,
    cycles_disagree=False,
    cycle_source="stroke",
)


def _with(**kw):
    return flags_for(**{**CLEAN, **kw})


def test_clean_gait_has_no_flags():
    assert _with() == []


def test_each_flag():
    rail = CLEAN["raw_counts"].copy()
    rail[10, 2] = 65535
    assert _with(samples_lost=25) == ["sample_gap"]
    assert _with(link_errors=1) == ["sample_gap"]
    assert _with(raw_counts=rail) == ["saturated"]
    assert _with(cycles_used=4) == ["short_cycles"]
    assert _with(cycles_detected=9) == ["short_cycles"]
    assert _with(measured=(20.0, 19.8)) == ["amplitude_short"]
    assert _with(commanded=(2.0, 20.0), measured=(0.5, 19.8)) == []  # tiny commands are not judged
    assert _with(thrust_std=0.2) == ["high_spread"]
    assert _with(cycles_disagree=True) == ["cycle_mismatch"]
    assert _with(cycle_source="firmware") == ["cycles_from_firmware"]


def test_flags_come_in_declared_order():
    got = _with(samples_lost=1, thrust_std=1.0, cycles_used=1)
    assert got == [f for f in FLAG_NAMES if f in got]
