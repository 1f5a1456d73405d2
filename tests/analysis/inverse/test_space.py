"""The feasible set: projection lands inside Eq. 1 and the box, the stencil projects as a coordinate walk would,
the coarse table is feasible."""

from __future__ import annotations

import numpy as np

from analysis.inverse.hj import STENCIL
from analysis.inverse.space import (
    coarse_table,
    feasible,
    make_gaits,
    project,
    project_stencil,
    sample_feasible,
    stroke_limit,
)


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


def test_the_stencil_is_the_coordinate_walk_projected_after_every_move():
    rng = np.random.default_rng(2)
    centre = sample_feasible(rng, 400)
    centre[:100, 1] = stroke_limit(centre[:100, 0])  # on Eq. 1's stroke edge, where the projections interact
    centre[100:150, 2] = 0.0
    centre[150:200, 0] = 2.0
    centre = project(centre)  # (2 Hz cut the amplitudes to its limits)
    step = rng.uniform(0.05, 8.0, (400, 1)) * np.array([0.125, 10.0, 10.0, 22.5])
    got = project_stencil(centre, step)
    offsets = STENCIL
    assert ((offsets + 1) @ 3 ** np.arange(4) == np.arange(81)).all()  # row order: o_0 varies fastest
    walk = np.repeat(centre[:, None], 81, axis=1)
    for j in range(4):  # move coordinate j, then project, as the sequential exploration does
        walk[..., j] += offsets[None, :, j] * step[:, None, j]
        walk = project(walk)
    assert np.array_equal(got, walk)
    assert np.array_equal(got[:, 40], centre)
    assert feasible(make_gaits(got.reshape(-1, 4), 0)).all()
