"""Figure of merit against hand computations (the arithmetic is written out)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from analysis.fom import efficiency_loss, figure_of_merit, tip_speed


def test_tip_speed_by_hand():
    # 40 deg at 2 Hz: the tip sweeps 4 * 40 = 160 deg per cycle = 160/360 of a circle of radius 0.18125 m
    # arc = 2 pi 0.18125 * 160/360 = 0.50615 m per cycle; times 2 cycles/s = 1.01229 m/s
    assert tip_speed(40, 2.0) == pytest.approx(2 * math.pi * 0.18125 * 160 / 360 * 2, rel=1e-12)
    assert tip_speed(40, 2.0) == pytest.approx(1.01229, abs=1e-5)


def test_three_gaits_by_hand():
    thrust = np.array([1.2, 0.5, -0.3])
    power = np.array([6.0, 2.5, 3.0])
    stroke = np.array([40.0, 15.0, 32.5])
    freq = np.array([2.0, 0.75, 1.5])
    # relative (v = 1 m/s): 1.2/6 = 0.2, 0.5/2.5 = 0.2, -0.3/3 = -0.1
    assert figure_of_merit(thrust, power) == pytest.approx([0.2, 0.2, -0.1])
    # tip speed: 1.01229 m/s; 2 pi 0.18125 (60/360) 0.75 = 0.142353; 2 pi 0.18125 (130/360) 1.5 = 0.616865
    v = tip_speed(stroke, freq)
    assert v == pytest.approx([1.012291, 0.142353, 0.616865], abs=1e-6)
    # eta: 1.2 * 1.012291 / 6 = 0.202458; 0.5 * 0.142353 / 2.5 = 0.028471; -0.3 * 0.616865 / 3 = -0.061686
    assert figure_of_merit(thrust, power, v) == pytest.approx([0.202458, 0.028471, -0.061686], abs=1e-6)


def test_efficiency_loss_and_zero_power():
    # |1.0 - 0.8| * 1 / 4 = 0.05
    assert efficiency_loss(1.0, 0.8, 4.0) == pytest.approx(0.05)
    assert np.isnan(figure_of_merit(1.0, 0.0))
