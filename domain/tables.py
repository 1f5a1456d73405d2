"""The paper's gait tables: the 864-gait Table "Gait Combinations", its holdout set and the dense interpolation grid."""

from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike

from domain.attainable import attainable
from domain.gait import GAIT_COLUMNS

#: the paper's Table "Gait Combinations" (commanded values): 6 x 6 x 6 x 4 = 864 gaits per direction; the keys are
#: the campaign file's [grid] keys
PAPER_GRID: dict[str, tuple[float, ...]] = {
    "stroke_amplitude_deg": (0.0, 15.0, 25.0, 32.5, 40.0, 55.0),
    "pitch_amplitude_deg": (0.0, 15.0, 25.0, 32.0, 38.0, 55.0),
    "frequency_hz": (0.75, 1.0, 1.25, 1.5, 1.75, 2.0),
    "stroke_pitch_offset_deg": (-22.5, 0.0, 22.5, 45.0),
}
STROKE_AMPLITUDES_DEG = PAPER_GRID["stroke_amplitude_deg"]
PITCH_AMPLITUDES_DEG = PAPER_GRID["pitch_amplitude_deg"]
FREQUENCIES_HZ = PAPER_GRID["frequency_hz"]
STROKE_PITCH_OFFSETS_DEG = PAPER_GRID["stroke_pitch_offset_deg"]

#: the paper's holdout (section "LSTM Results"): any gait at 1.25 Hz, or offset 0, or a stroke or pitch amplitude of 25
HOLDOUT_FREQUENCY_HZ = 1.25
HOLDOUT_OFFSET_DEG = 0.0
HOLDOUT_AMPLITUDE_DEG = 25.0

#: the dense interpolation grid the paper describes: 56 x 56 x 11 x 13 = 448,448 points (the paper says 435,600)
GRID_AMPLITUDES_DEG = tuple(float(a) for a in range(0, 56))
GRID_FREQUENCIES_HZ = tuple(0.75 + 0.125 * i for i in range(11))
GRID_OFFSETS_DEG = tuple(-22.5 + 5.625 * i for i in range(13))
GRID_POINTS = len(GRID_AMPLITUDES_DEG) ** 2 * len(GRID_FREQUENCIES_HZ) * len(GRID_OFFSETS_DEG)
PAPER_GRID_COUNT = 435_600

#: the box the table and the grid span, columns 0-3 of the gait array (frequency, stroke, pitch, offset)
LOWER = np.array([min(FREQUENCIES_HZ), min(STROKE_AMPLITUDES_DEG), min(PITCH_AMPLITUDES_DEG),
                  min(STROKE_PITCH_OFFSETS_DEG)])
UPPER = np.array([max(FREQUENCIES_HZ), max(STROKE_AMPLITUDES_DEG), max(PITCH_AMPLITUDES_DEG),
                  max(STROKE_PITCH_OFFSETS_DEG)])


def in_holdout(
    frequency_hz: ArrayLike, stroke_deg: ArrayLike, pitch_deg: ArrayLike, offset_deg: ArrayLike
) -> np.ndarray:
    """The paper's holdout predicate: f == 1.25 Hz, or offset == 0, or stroke == 25 deg, or pitch == 25 deg.

    Compared within 1e-6 so that values read back from Parquet match. Direction does not matter: a backward gait
    is held out exactly when its forward twin is.
    """
    def near(x: ArrayLike, v: float) -> np.ndarray:
        return np.isclose(np.asarray(x, float), v, rtol=0.0, atol=1e-6)

    return (
        near(frequency_hz, HOLDOUT_FREQUENCY_HZ)
        | near(offset_deg, HOLDOUT_OFFSET_DEG)
        | near(stroke_deg, HOLDOUT_AMPLITUDE_DEG)
        | near(pitch_deg, HOLDOUT_AMPLITUDE_DEG)
    )


def paper_table(directions: tuple[int, ...] = (0,)) -> pd.DataFrame:
    """The 864 commanded gaits of the paper's table (per direction), columns GAIT_COLUMNS."""
    rows = itertools.product(
        FREQUENCIES_HZ, STROKE_AMPLITUDES_DEG, PITCH_AMPLITUDES_DEG, STROKE_PITCH_OFFSETS_DEG, directions
    )
    df = pd.DataFrame(list(rows), columns=list(GAIT_COLUMNS))
    df["direction"] = df["direction"].astype("int8")
    return df


def holdout_count(directions: tuple[int, ...] = (0,)) -> tuple[int, int]:
    """(held out, remaining for training and testing) gaits of the paper's table: (489, 375) per direction."""
    t = paper_table(directions)
    held = in_holdout(t.frequency_hz, t.stroke_amplitude_deg, t.pitch_amplitude_deg, t.stroke_pitch_offset_deg)
    return int(held.sum()), int((~held).sum())


def dense_grid(direction: int = 0) -> pd.DataFrame:
    """The paper's interpolation grid for one direction: GRID_POINTS (448,448) rows, GAIT_COLUMNS + `attainable`.

    Order: frequency, offset, stroke, pitch (pitch fastest). Built with numpy broadcasting, no Python loop per point.
    """
    f, o, s, p = np.meshgrid(
        np.asarray(GRID_FREQUENCIES_HZ), np.asarray(GRID_OFFSETS_DEG),
        np.asarray(GRID_AMPLITUDES_DEG), np.asarray(GRID_AMPLITUDES_DEG), indexing="ij",
    )
    df = pd.DataFrame({
        "frequency_hz": f.ravel(),
        "stroke_amplitude_deg": s.ravel(),
        "pitch_amplitude_deg": p.ravel(),
        "stroke_pitch_offset_deg": o.ravel(),
        "direction": np.full(f.size, direction, dtype="int8"),
    })
    df["attainable"] = attainable(df.frequency_hz, df.stroke_amplitude_deg, df.pitch_amplitude_deg)
    return df
