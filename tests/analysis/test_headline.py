"""The headline comparison: both weights fly the same requests; measured figures come from the plant, not the model."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.closed_loop.loop import ModelPlant
from analysis.headline import HEADLINE_WEIGHTS, compare, fly, headline
from analysis.inverse.forward import AnalyticModel
from analysis.inverse.search import Selector
from analysis.sweep import REQUESTS_DROPPED, request_set

MODEL = AnalyticModel("pdms-1-10")
REQUESTS = request_set("normal", 2025, 40)


@pytest.fixture(scope="module")
def selector() -> Selector:
    return Selector(MODEL, "gps")


class Biased:
    """A plant whose fin gives 0.1 N more than the model says and 10 % more power (counts its cycles)."""

    def __init__(self) -> None:
        self.cycles = 0

    def run_cycle(self, gait):
        self.cycles += 1
        t, p = MODEL.predict(np.asarray(gait, float)[None])
        return float(t[0]) + 0.1, 1.1 * float(p[0])


def test_model_only_trades_thrust_error_for_power(selector):
    out = headline(selector, REQUESTS)
    assert out["predicted_thrust_loss_added_n"] > 0.0
    assert out["predicted_power_saved_w"] > 0.0
    assert 0.0 < out["predicted_power_saved_pct"] < 100.0
    assert "measured_power_saved_w" not in out


def test_a_perfect_plant_measures_what_the_model_predicts(selector):
    flight = fly(selector, REQUESTS, HEADLINE_WEIGHTS[0], ModelPlant(MODEL))
    assert flight.requests == len(REQUESTS) - REQUESTS_DROPPED
    assert flight.measured_loss_thrust_n == pytest.approx(flight.predicted_loss_thrust_n, abs=1e-9)
    assert flight.measured_power_w == pytest.approx(flight.predicted_power_w, rel=1e-9)


def test_measured_figures_come_from_the_plant(selector):
    plants = (Biased(), Biased())
    out = headline(selector, REQUESTS, plants)
    assert [p.cycles for p in plants] == [len(REQUESTS)] * 2  # every request ran a cycle on its weight's plant
    # 10 % more power on the bench: the measured saving is 1.1 x the predicted one
    assert out["measured_power_saved_w"] == pytest.approx(1.1 * out["predicted_power_saved_w"], rel=1e-9)
    assert out["measured_power_saved_pct"] == pytest.approx(out["predicted_power_saved_pct"], rel=1e-9)
    # pure thrust (1, 0, 0) meets the requests on the model: on the biased plant it misses by ~0.1 N
    assert out["predicted_loss_thrust_at_1_0_0_n"] < 0.01
    assert out["measured_loss_thrust_at_1_0_0_n"] == pytest.approx(0.1, abs=0.01)


def test_compare_is_the_difference_of_the_two_flights(selector):
    a = fly(selector, REQUESTS, HEADLINE_WEIGHTS[0], Biased())
    b = fly(selector, REQUESTS, HEADLINE_WEIGHTS[1], Biased())
    out = compare(a, b)
    assert out["measured_thrust_loss_added_n"] == pytest.approx(a.measured_loss_thrust_n - b.measured_loss_thrust_n)
    assert out["predicted_power_saved_w"] == pytest.approx(b.predicted_power_w - a.predicted_power_w)
