"""Cycle detection on synthetic angle traces with a known lag, noise and backlash."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.cycles import choose, detect_cycles, parse_keep, upward_crossings

FS = 1000.0


def _trace(f=1.5, stroke=30.0, pitch=20.0, lag=0.04, n=10, noise=0.07, seed=0, ramp=0.5):
    rng = np.random.default_rng(seed)
    period = 1 / f
    t0 = 0.3
    t_end = t0 + (ramp + n + ramp) * period + 0.3
    t = np.arange(0, t_end, 1 / FS)
    tau = t - t0 - ramp * period  # steady cycle 1 starts at tau = 0
    cycle = np.where(tau < 0, 0, np.minimum(np.floor(tau / period) + 1, n + 1)).astype(int)
    cycle[t < t0] = 0
    rise = np.clip((t - t0) / (ramp * period), 0, 1)
    fall = np.clip((t0 + (2 * ramp + n) * period - t) / (ramp * period), 0, 1)
    env = rise * fall
    phase = 2 * np.pi * f * (t - lag - t0 - ramp * period)
    s = env * stroke * np.sin(phase) + rng.normal(0, noise, len(t))
    s = np.round(s / 0.4) * 0.4  # backlash-like steps
    p = env * pitch * np.sin(phase + 0.4) + rng.normal(0, noise, len(t))
    truth = t0 + ramp * period + lag + np.arange(n) * period
    return t, s, p, cycle, truth


def test_detects_ten_cycles_with_their_lag():
    t, s, p, cycle, truth = _trace()
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS)
    assert c.source == "stroke"
    assert list(c.numbers) == list(range(1, 11))
    assert np.max(np.abs(c.starts - truth)) < 0.003
    assert c.lag_s == pytest.approx(0.04, abs=0.003)
    assert not c.disagree and c.missing == ()


def test_small_stroke_falls_back_to_pitch_then_firmware():
    t, s, p, cycle, truth = _trace(stroke=0.0)
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS, pitch_lead_deg=np.degrees(0.4))
    assert c.source == "pitch" and list(c.numbers) == list(range(1, 11)) and not c.disagree
    assert c.lag_s == pytest.approx(0.04, abs=0.003)  # the servo lag, the pitch's own lead taken out
    assert np.max(np.abs(c.starts - truth)) < 0.003
    t, s, p, cycle, _ = _trace(stroke=0.0, pitch=0.0)
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS)
    assert c.source == "firmware" and len(c.numbers) == 10


def test_nine_cycles_are_reported_missing():
    t, s, p, cycle, _ = _trace(n=9)
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS)
    assert 10 in c.missing and c.disagree


def test_wrong_frequency_measurement_disagrees_with_firmware():
    t, s, p, cycle, _ = _trace(f=1.5)
    s = 30 * np.sin(2 * np.pi * 1.2 * t)  # the fin did not follow the commanded 1.5 Hz
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS)
    assert c.disagree


def test_keep_middle_five():
    t, s, p, cycle, _ = _trace()
    c = detect_cycles(t, s, p, cycle, 1.5, 10, FS)
    mask = choose(c, parse_keep("4-8"))
    assert list(c.numbers[mask]) == [4, 5, 6, 7, 8]
    with pytest.raises(ValueError, match="4-8"):
        parse_keep("middle")


def test_upward_crossings_need_hysteresis():
    t = np.linspace(0, 1, 1001)
    x = 0.01 * np.sin(2 * np.pi * 50 * t)  # chatter around zero
    assert len(upward_crossings(t, x, hysteresis=0.1)) == 0
    # the start at t=0 does not count: the signal was never below -hysteresis before it
    assert upward_crossings(t, np.sin(2 * np.pi * 3 * t), 0.2) == pytest.approx([1 / 3, 2 / 3], abs=1e-6)
