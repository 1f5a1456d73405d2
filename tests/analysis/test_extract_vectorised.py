"""The vectorised cycle steps (analysis.cycles.firmware_windows, _match) give what their former loops gave, exactly,
on random counters and crossings: missing cycles, counters that go back, crossings off the grid, none at all."""

from __future__ import annotations

import numpy as np
import pytest

from analysis import cycles


def _windows_loop(t: np.ndarray, cycle: np.ndarray, n_cycles: int) -> tuple[np.ndarray, np.ndarray]:
    starts, ends = np.full(n_cycles, np.nan), np.full(n_cycles, np.nan)
    for k in range(1, n_cycles + 1):
        sel = np.flatnonzero(cycle == k)
        if len(sel):
            starts[k - 1] = t[sel[0]]
            nxt = sel[-1] + 1
            ends[k - 1] = t[nxt] if nxt < len(t) else t[sel[-1]]
    return starts, ends


def _match_loop(crossings: np.ndarray, fw_start: np.ndarray, period: float, n_cycles: int) -> tuple:
    t_ref = fw_start[0]
    rel = (crossings - t_ref + 0.25 * period) % period - 0.25 * period
    near = crossings[(crossings >= t_ref - 0.25 * period) & (crossings <= t_ref + (n_cycles + 0.75) * period)]
    lag = float(np.median(rel[np.isin(crossings, near)])) if len(near) else 0.0
    starts, numbers = [], []
    for k in range(1, n_cycles + 2):
        expected = t_ref + (k - 1) * period + lag
        d = np.abs(crossings - expected)
        j = int(np.argmin(d)) if len(d) else -1
        if j >= 0 and d[j] <= 0.25 * period:
            starts.append(crossings[j])
            numbers.append(k)
    starts_a, numbers_a = np.asarray(starts), np.asarray(numbers)
    s, e, nums = [], [], []
    for i in range(len(starts_a) - 1):
        if numbers_a[i + 1] == numbers_a[i] + 1 and numbers_a[i] <= n_cycles:
            s.append(starts_a[i])
            e.append(starts_a[i + 1])
            nums.append(numbers_a[i])
    s_a, e_a = np.asarray(s), np.asarray(e)
    periods_off = len(s_a) and np.any(np.abs((e_a - s_a) - period) > 0.1 * period)
    missing = tuple(k for k in range(1, n_cycles + 1) if k not in set(nums))
    return s_a, e_a, np.asarray(nums, dtype=int), lag, missing, bool(periods_off) or bool(missing)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b, equal_nan=True)


@pytest.mark.parametrize("seed", range(60))
def test_firmware_windows_as_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(0, 400))
    t = np.cumsum(rng.uniform(0.5, 1.5, n)) * 1e-3
    n_cycles = int(rng.integers(0, 12))
    if seed % 3 == 0:  # a counter that rises and falls back, with values outside 1..n_cycles
        cycle = rng.integers(-1, n_cycles + 3, n)
    else:  # ramp-in 0, cycles 1..N (some missing), ramp-out N+1
        cycle = np.sort(rng.integers(0, n_cycles + 2, n))
        cycle[cycle == int(rng.integers(1, n_cycles + 2))] = 0
    got, want = cycles.firmware_windows(t, cycle, n_cycles), _windows_loop(t, cycle, n_cycles)
    assert _same(got[0], want[0]) and _same(got[1], want[1])


@pytest.mark.parametrize("seed", range(80))
def test_match_as_the_loop(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n_cycles, period = int(rng.integers(1, 12)), float(rng.uniform(0.4, 1.4))
    t0 = float(rng.uniform(0, 3))
    fw_start = t0 + np.arange(n_cycles) * period
    lag = float(rng.uniform(-0.2, 0.6)) * period
    crossings = t0 + lag + np.arange(-1, n_cycles + 2) * period + rng.normal(0, 0.05 + 0.1 * (seed % 4), n_cycles + 3)
    crossings = np.sort(crossings[rng.uniform(size=len(crossings)) > 0.2 * (seed % 3)])  # some missing
    if seed % 17 == 0:
        crossings = np.zeros(0)
    got = cycles._match(crossings, fw_start, period, "stroke", n_cycles)
    s, e, nums, lag_want, missing, disagree = _match_loop(crossings, fw_start, period, n_cycles)
    assert _same(got.starts, s.astype(float)) and _same(got.ends, e.astype(float)) and _same(got.numbers, nums)
    assert (got.lag_s, got.missing, got.disagree) == (lag_want, missing, disagree)
