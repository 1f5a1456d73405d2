"""Eq. 1's attainable region, the paper's table, the holdout count and the dense interpolation grid."""

from __future__ import annotations

import numpy as np

from domain.attainable import attainable
from domain.tables import GRID_POINTS, PAPER_GRID_COUNT, dense_grid, holdout_count, in_holdout, paper_table


def test_attainable_bounds_at_two_hertz():
    # f = 2: stroke < 97 - 60 = 37, pitch < 75 - 52 = 23 (strict), amplitude 0 counts as inside
    f = np.full(5, 2.0)
    stroke = np.array([36.9, 37.0, 0.0, 10.0, 36.9])
    pitch = np.array([22.9, 10.0, 0.0, 23.0, -1.0])
    assert attainable(f, stroke, pitch).tolist() == [True, False, True, False, False]


def test_attainable_is_vectorised_and_broadcasts():
    out = attainable(np.array([[0.75], [2.0]]), np.array([[55.0, 30.0]]), 10.0)
    # 0.75 Hz: stroke bound 74.5, both in; 2 Hz: bound 37, 55 out, 30 in
    assert out.shape == (2, 2)
    assert out.tolist() == [[True, True], [False, True]]


def test_paper_table_has_864_gaits_per_direction():
    assert len(paper_table()) == 864
    both = paper_table((0, 1))
    assert len(both) == 1728 and sorted(both.direction.unique()) == [0, 1]


def test_holdout_count():
    # kept: 5 frequencies x 5 strokes x 5 pitches x 3 offsets = 375 of 864
    assert holdout_count() == (489, 375)
    assert holdout_count((0, 1)) == (978, 750)


def test_holdout_predicate_each_criterion():
    f = np.array([1.25, 1.5, 1.5, 1.5, 1.5])
    s = np.array([40.0, 40.0, 25.0, 40.0, 40.0])
    p = np.array([32.0, 32.0, 32.0, 25.0, 32.0])
    o = np.array([22.5, 0.0, 22.5, 22.5, 22.5])
    assert in_holdout(f, s, p, o).tolist() == [True, True, True, True, False]
    assert in_holdout(1.2500001, 40, 32, 22.5)  # float noise of 1e-7 (Parquet round trips) still matches
    assert not in_holdout(1.251, 40, 32, 22.5)


def test_dense_grid_count_and_axes():
    g = dense_grid()
    assert GRID_POINTS == 448_448 == 56 * 56 * 11 * 13 and PAPER_GRID_COUNT == 435_600
    assert len(g) == GRID_POINTS
    assert g.frequency_hz.nunique() == 11 and g.stroke_pitch_offset_deg.nunique() == 13
    assert g.stroke_amplitude_deg.min() == 0 and g.stroke_amplitude_deg.max() == 55
    assert np.isclose(g.stroke_pitch_offset_deg.max(), 45.0) and np.isclose(g.frequency_hz.max(), 2.0)
    assert not g.duplicated(["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg",
                             "stroke_pitch_offset_deg"]).any()
    assert g.attainable.sum() == attainable(g.frequency_hz, g.stroke_amplitude_deg, g.pitch_amplitude_deg).sum()
    assert 0 < g.attainable.sum() < len(g)
    assert (dense_grid(1).direction == 1).all()
