"""The planner's GP couples a gait with its backward twin: the direction correlation is learned from the data (near
-1 for a mirrored output, near +1 for an even one, near 0 for unrelated directions), and measuring a gait then
informs its twin's prediction and the acquisition's value of that twin."""

from __future__ import annotations

import math

import numpy as np

from analysis.planner.gp import GP


def field(x: np.ndarray) -> np.ndarray:
    """A smooth 4-D response on [0, 1]^4."""
    return np.sin(6.0 * x[:, 0]) * np.cos(5.0 * x[:, 1]) + 0.5 * np.sin(7.0 * x[:, 2] + 3.0 * x[:, 3])


def twin_data(n: int, sign: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """n forward gaits and n backward ones elsewhere in the box; the backward value is sign x the forward field."""
    rng = np.random.Generator(np.random.PCG64(seed))
    x = rng.uniform(size=(2 * n, 4))
    d = np.repeat([0, 1], n)
    y = np.where(d == 0, 1.0, sign) * field(x) + rng.normal(0.0, 0.01, 2 * n)
    return x, d, y, np.full(2 * n, 0.01)


def test_the_direction_correlation_is_learned_from_mirrored_and_even_outputs() -> None:
    rho = {}
    for name, sign in (("mirrored", -1.0), ("even", 1.0)):
        x, d, y, se = twin_data(60, sign)
        gp = GP(None, True).fit(x, d, y, se, maxiter=200)
        rho[name] = math.tanh(gp.theta[5])
    assert rho["mirrored"] < -0.99 and rho["even"] > 0.99, rho
    # unrelated directions: the backward output is another field
    rng = np.random.Generator(np.random.PCG64(1))
    x = rng.uniform(size=(120, 4))
    d = np.repeat([0, 1], 60)
    y = np.where(d == 0, field(x), np.cos(4.0 * x[:, 3] + 2.0 * x[:, 0])) + rng.normal(0.0, 0.01, 120)
    gp = GP(None, True).fit(x, d, y, np.full(120, 0.01), maxiter=200)
    assert abs(math.tanh(gp.theta[5])) < 0.6, math.tanh(gp.theta[5])


def test_a_measured_gait_informs_its_twin_and_the_acquisition_values_the_twin_less() -> None:
    x, d, y, se = twin_data(60, -1.0)
    gp = GP(None, True).fit(x, d, y, se, maxiter=200)
    probe = np.array([[0.37, 0.61, 0.18, 0.83]])
    twin_truth = -field(probe)[0]
    mean, var = gp.predict(probe, np.array([1]))
    # after measuring the probe's forward gait, its backward twin is predicted from it
    gp2 = GP(gp.theta, True).fit(np.vstack([x, probe]), np.append(d, 0), np.append(y, field(probe)),
                                 np.append(se, 0.01), optimise=False)
    mean2, var2 = gp2.predict(probe, np.array([1]))
    assert var2[0] < 0.3 * var[0]
    assert abs(mean2[0] - twin_truth) < 3.0 * math.sqrt(var2[0]) + 0.02
    # the acquisition: measuring the twin of a measured gait removes less variance than measuring an unmeasured one
    other = np.array([[0.63, 0.39, 0.82, 0.17]])  # neither direction measured
    xi, di = np.vstack([probe, probe, other, other]), np.array([0, 1, 0, 1])
    red = gp2.variance_reduction(xi, di, np.vstack([probe, other]), np.array([1, 1]), 0.01 / gp2.sd ** 2)
    assert red[0] < 0.3 * red[1], red


def test_a_one_direction_gp_keeps_the_directions_apart() -> None:
    x, d, y, se = twin_data(40, -1.0)
    fwd = d == 0
    gp = GP(None, False).fit(x[fwd], d[fwd], y[fwd], se[fwd])
    assert np.allclose(gp.kernel(x[:3], np.zeros(3, int), x[:3], np.ones(3, int)), 0.0)
    assert np.all(np.diag(gp.kernel(x[:3], np.zeros(3, int), x[:3], np.zeros(3, int))) > 0)
