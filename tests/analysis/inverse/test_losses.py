"""Weights validation and the losses of Eq. loss1-loss3 and lossfom against hand arithmetic."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.inverse.losses import (
    StepSizes,
    Weights,
    kinematic_loss,
    nondimensional_thrust_loss,
    thrust_loss,
    total_loss,
)


@pytest.mark.parametrize("values", [(0.5, 0.5, 0.1), (1.2, -0.1, -0.1), (0.3, 0.3, 0.3), (math.nan, 0.5, 0.5)])
def test_bad_weights_are_refused(values):
    with pytest.raises(ValueError, match="weights"):
        Weights(*values)


def test_weights_within_tolerance_are_accepted():
    w = Weights(0.8, 0.0, 0.2 + 5e-10)
    assert w.as_array() == pytest.approx([0.8, 0.0, 0.2])
    with pytest.raises(ValueError, match="sum to 1"):
        Weights(0.8, 0.0, 0.2 + 5e-9)


@pytest.mark.parametrize("text", ["0.8,0.2", "a,b,c", "0.8;0;0.2", ""])
def test_weights_parse_errors_name_the_format(text):
    with pytest.raises(ValueError, match="WT,WK,WP"):
        Weights.parse(text)


def test_weights_parse():
    assert Weights.parse("0.8, 0, 0.2") == Weights(0.8, 0.0, 0.2)


def test_step_sizes_must_be_positive():
    with pytest.raises(ValueError):
        StepSizes(0.0, 10, 10, 22.5)
    assert StepSizes.parse("0.5,5,5,10").as_array() == pytest.approx([0.5, 5, 5, 10])


def test_kinematic_loss_by_hand():
    steps = StepSizes(0.25, 10.0, 10.0, 22.5)
    cur = np.array([1.0, 20.0, 10.0, 0.0, 0])
    new = np.array([1.5, 26.0, 18.0, 22.5, 0])
    # (0.5/0.25, 6/10, 8/10, 22.5/22.5) = (2, 0.6, 0.8, 1): sqrt(4 + 0.36 + 0.64 + 1) = sqrt(6)
    assert kinematic_loss(cur, new, steps) == pytest.approx(math.sqrt(6.0))


def test_direction_switch_is_priced_by_the_signed_pitch():
    steps = StepSizes(0.25, 10.0, 10.0, 22.5)
    fwd = np.array([1.0, 20.0, 15.0, 0.0, 0])
    bwd = np.array([1.0, 20.0, 15.0, 0.0, 1])
    # pitch +15 -> -15: 30 / 10 = 3
    assert kinematic_loss(fwd, bwd, steps) == pytest.approx(3.0)
    # at pitch 0 the two directions are the same motion
    assert kinematic_loss(fwd * [1, 1, 0, 1, 1], bwd * [1, 1, 0, 1, 1], steps) == pytest.approx(0.0)
    # an extra switch cost adds in quadrature: sqrt(3^2 + 4^2) = 5
    assert kinematic_loss(fwd, bwd, StepSizes(0.25, 10.0, 10.0, 22.5, 4.0)) == pytest.approx(5.0)


def test_total_loss_by_hand():
    # L_T = |0.6 - 0.45| = 0.15; L = 0.7 * 0.15 + 0.1 * 2 + 0.2 * 3 = 0.105 + 0.2 + 0.6 = 0.905
    l_t = thrust_loss(0.6, 0.45)
    assert l_t == pytest.approx(0.15)
    assert total_loss(np.array([0.7, 0.1, 0.2]), l_t, 2.0, 3.0) == pytest.approx(0.905)


def test_nondimensional_loss_by_hand():
    # |1.0 - 0.8| * 1 m/s / 4 W = 0.05; zero power has no efficiency: +inf so a search never picks it
    assert nondimensional_thrust_loss(1.0, 0.8, 4.0) == pytest.approx(0.05)
    assert nondimensional_thrust_loss(1.0, 0.8, 0.0) == math.inf
