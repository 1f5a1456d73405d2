"""Per-cycle values on synthetic signals whose means, amplitudes and phases are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.cycle_stats import Signals, cycle_values, phase_offset_deg, power_w, resample_cycle

FS = 1000.0


def _signals(f=1.0, stroke=30.0, pitch=20.0, offset_deg=22.5, thrust_mean=0.8, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(0, 12 / f, 1 / FS)
    w = 2 * np.pi * f
    n = len(t)
    return Signals(
        t=t,
        stroke_deg=stroke * np.sin(w * t) + rng.normal(0, 0.07, n),
        pitch_deg=pitch * np.sin(w * t + np.radians(offset_deg)) + rng.normal(0, 0.07, n),
        thrust_n=thrust_mean + 0.5 * np.sin(2 * w * t) + rng.normal(0, 0.005, n),
        lift_n=0.3 * np.sin(w * t),
        side_n=np.zeros(n),
        stroke_current_a=1.0 + 0.5 * np.sin(2 * w * t),
        pitch_current_a=np.full(n, 0.25),
        supply_v=np.full(n, 4.98),
        cycle=np.ones(n, dtype=int),
        fs=FS,
    )


def test_power_is_eq2():
    assert power_w(np.array([4.98]), np.array([1.0]), np.array([0.5]))[0] == pytest.approx(4.98 * 1.5)


def test_cycle_means_amplitudes_and_offset():
    sig = _signals()
    v = cycle_values(sig, 3.0, 4.0, 1.0)
    assert v["thrust_n"] == pytest.approx(0.8, abs=0.003)
    assert v["lift_n"] == pytest.approx(0.0, abs=0.003)
    assert v["power_w"] == pytest.approx(4.98 * 1.25, rel=1e-3)
    assert v["stroke_amplitude_deg"] == pytest.approx(30.0, abs=0.3)
    assert v["pitch_amplitude_deg"] == pytest.approx(20.0, abs=0.3)
    assert v["pitch_lead_deg"] == pytest.approx(22.5, abs=0.5)  # raw lead; extract turns it into an SPO


def test_backward_offset_wraps():
    t = np.arange(0, 2, 1 / FS)
    s = np.sin(2 * np.pi * t)
    p = np.sin(2 * np.pi * t + np.radians(22.5 + 180))
    assert phase_offset_deg(t, s, p, 1.0) == pytest.approx(-157.5, abs=0.1)


def test_resample_cycle_on_phase_grid():
    sig = _signals(f=2.0)
    h = resample_cycle(sig, 1.0, 1.5, 100)
    assert h["phase"][0] == pytest.approx(0.005)
    expected = 30 * np.sin(2 * np.pi * h["phase"])
    assert np.max(np.abs(h["stroke_deg"] - expected)) < 0.5
    assert np.mean(h["thrust_n"]) == pytest.approx(0.8, abs=0.01)


def test_spo_convention_round_trip():
    from analysis.kinematics import commanded_angles, spo_from_pitch_lead

    phase = np.arange(1000) / 1000
    for spo, direction in ((-22.5, 0), (0.0, 0), (45.0, 0), (22.5, 1)):
        s, p = commanded_angles(30.0, 20.0, spo, direction, phase)
        lead = phase_offset_deg(phase, s, p, 1.0)
        assert spo_from_pitch_lead(lead, direction) == pytest.approx(spo, abs=0.01)


def test_all_cycles_at_once_equal_one_by_one():
    """cycle_values_many (the extraction's path) gives exactly cycle_values' floats: cycles of different lengths in
    samples, one running past the end of the data, one empty span."""
    from analysis.cycle_stats import cycle_values_many

    sig = _signals(f=1.3)
    starts = np.array([0.5, 1.27, 2.03, 2.81, 3.6001, 11.5, 9.2])
    ends = np.array([1.27, 2.03, 2.81, 3.6001, 4.4, 12.5, 9.2])
    many = cycle_values_many(sig, starts, ends, 1.3)
    for s, e, got in zip(starts, ends, many, strict=True):
        one = cycle_values(sig, float(s), float(e), 1.3)
        assert got.keys() == one.keys()
        for k, v in one.items():
            assert got[k] == v or (np.isnan(v) and np.isnan(got[k])), (s, k)


def test_upward_crossings_match_the_state_machine():
    """The vectorised detector against the arming state machine it replaced, on noisy and flat signals."""
    from analysis.cycles import upward_crossings

    def loop(t, x, h):
        out, armed = [], False
        for i in range(len(x)):
            if x[i] < -h:
                armed = True
            elif x[i] >= 0 and armed and i > 0:
                x0, x1 = x[i - 1], x[i]
                frac = 0.0 if x1 == x0 else -x0 / (x1 - x0)
                out.append(t[i - 1] + frac * (t[i] - t[i - 1]))
                armed = False
        return np.asarray(out, dtype=float)

    rng = np.random.default_rng(3)
    t = np.arange(0, 8, 1 / FS)
    for x in (np.sin(2 * np.pi * 1.1 * t) + rng.normal(0, 0.3, len(t)), np.zeros(len(t)),
              np.sign(np.sin(2 * np.pi * 0.7 * t)), rng.normal(0, 1, 50)):
        tt = t[:len(x)]
        assert np.array_equal(upward_crossings(tt, x, 0.25), loop(tt, x, 0.25))
