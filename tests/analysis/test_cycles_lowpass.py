"""analysis.cycles.lowpass gives exactly scipy.signal.sosfiltfilt's floats (its steps with the filter state cached)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from analysis.cycles import lowpass


@pytest.mark.parametrize(("n", "fs", "cutoff", "rows"), [(12320, 1000.0, 15.0, 4), (12320, 1000.0, 3.0, 1),
                                                         (31, 1000.0, 8.0, 1), (500, 200.0, 40.0, 2),
                                                         (10000, 1000.0, 250.0, 1)])
def test_lowpass_is_sosfiltfilt_bit_for_bit(n: int, fs: float, cutoff: float, rows: int) -> None:
    rng = np.random.default_rng(n + rows)
    x = np.cumsum(rng.normal(size=(rows, n)), axis=1) * 10.0
    x = x[0] if rows == 1 else x
    want = signal.sosfiltfilt(signal.butter(4, cutoff, fs=fs, output="sos"), x)
    got = lowpass(x, fs, cutoff)
    assert got.shape == want.shape and got.dtype == want.dtype and got.strides == want.strides
    assert np.array_equal(got.view(np.uint64) if got.flags.c_contiguous else np.ascontiguousarray(got).view(np.uint64),
                          np.ascontiguousarray(want).view(np.uint64))
    if rows > 1:  # each row as its own call: the same values
        assert all(np.array_equal(lowpass(x[i], fs, cutoff), got[i]) for i in range(rows))


def test_short_or_unfilterable_input_is_returned_as_float() -> None:
    x = np.arange(20, dtype=np.int64)
    assert np.array_equal(lowpass(x, 1000.0, 15.0), x.astype(float))
    assert np.array_equal(lowpass(np.arange(100.0), 100.0, 60.0), np.arange(100.0))
