"""The adaptive planner integrates its variance over the continuous attainable space: the integration points are
attainable (Eq. 1), inside the candidates' box, off the table's values, both directions in turn, and the same for the
same seed (resume re-derives them)."""

from __future__ import annotations

import numpy as np

from analysis.planner.strategy import integration_points
from domain.attainable import attainable
from domain.tables import PAPER_GRID


def paper_table() -> tuple[np.ndarray, np.ndarray]:
    """The paper's 864 forward gaits and their twins as (frequency, stroke, pitch, offset) rows and directions."""
    axes = [PAPER_GRID[k] for k in ("frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg",
                                    "stroke_pitch_offset_deg")]
    g = np.array(np.meshgrid(*axes, indexing="ij")).reshape(4, -1).T
    return np.concatenate([g, g]), np.repeat([0, 1], len(g))


def test_integration_points_are_attainable_continuous_gaits_in_the_box_with_both_directions() -> None:
    g, d = paper_table()
    x, di = integration_points(g, d, 1728, seed=3)
    assert x.shape == (1728, 4) and di.shape == (1728,)
    lo, hi = g.min(0), g.max(0)
    gaits = lo + x * (hi - lo)
    assert np.all((x >= 0) & (x <= 1))
    assert attainable(gaits[:, 0], gaits[:, 1], gaits[:, 2]).all()
    assert not np.isin(gaits[:, 0], PAPER_GRID["frequency_hz"]).any()  # continuous, not the table's values
    assert np.array_equal(np.bincount(di), [864, 864])
    # uniform over the attainable region: more low-frequency points than high (Eq. 1 narrows with frequency)
    assert (gaits[:, 0] < 1.375).sum() > 1.3 * (gaits[:, 0] >= 1.375).sum()


def test_integration_points_are_the_same_for_the_same_seed_and_differ_for_another() -> None:
    g, d = paper_table()
    a, b, c = (integration_points(g, d, 500, seed=s)[0] for s in (7, 7, 8))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_a_box_without_attainable_volume_gives_no_points() -> None:
    g = np.array([[2.0, 55.0, 55.0, 0.0], [2.0, 55.0, 55.0, 45.0]])  # stroke 55 at 2 Hz is outside Eq. 1
    x, di = integration_points(g, np.zeros(2, int), 100, seed=0)
    assert x.shape == (0, 4) and di.shape == (0,)
