"""The feasible set: projection lands inside Eq. 1 and the box, the coarse table is feasible."""

from __future__ import annotations

import numpy as np

from analysis.inverse.space import coarse_table, feasible, make_gaits, project, sample_feasible


def test_projection_always_lands_inside():
    rng = np.random.default_rng(0)
    wild = rng.uniform([-1, -20, -20, -60], [4, 90, 90, 90], (5000, 4))
    assert feasible(make_gaits(project(wild), 0)).all()


def test_projection_keeps_feasible_points():
    kin = sample_feasible(np.random.default_rng(1), 1000)
    assert np.allclose(project(kin), kin)


def test_edges_are_excluded_as_eq1_says():
    # at 2 Hz stroke must stay below 37 deg and pitch below 23 deg (strict inequalities)
    assert not feasible(np.array([[2.0, 37.0, 10.0, 0.0, 0.0]]))[0]
    assert not feasible(np.array([[2.0, 10.0, 23.0, 0.0, 0.0]]))[0]
    assert feasible(np.array([[2.0, 36.99, 22.99, 0.0, 1.0]]))[0]


def test_coarse_table_is_feasible():
    table = coarse_table()
    assert len(table) == 6 * 8 * 8 * 4
    assert feasible(make_gaits(table, 1)).all()
