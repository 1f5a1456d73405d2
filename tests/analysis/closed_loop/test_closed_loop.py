"""Vehicle, controller and loop: a constant-speed mission is tracked with the analytic model as plant."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.closed_loop.controller import Mission, thrust_request
from analysis.closed_loop.loop import ModelPlant, run_closed_loop, summary
from analysis.closed_loop.plots import plot_run
from analysis.closed_loop.vehicle import VehicleParams, VehicleState, step
from analysis.inverse import Selector, Weights
from analysis.inverse.forward import AnalyticModel


def test_vehicle_reaches_its_terminal_speed():
    p = VehicleParams()
    # terminal speed where thrust = drag: v = sqrt(T / (1/2 rho C_D A)) = sqrt(0.5 / 4.2) = 0.345 m/s
    s = VehicleState()
    for _ in range(600):
        s = step(p, s, 0.5, 0.5)
    assert s.speed_m_s == pytest.approx(np.sqrt(0.5 / p.drag_gain), rel=1e-6)
    assert s.t_s == pytest.approx(300.0)


def test_vehicle_coasts_down_without_thrust():
    s = step(VehicleParams(), VehicleState(0.0, 0.0, 0.3), 0.0, 5.0)
    assert 0.0 < s.speed_m_s < 0.3 and s.position_m > 0


def test_mission_parse_and_reference():
    m = Mission.parse("position:0:0,10:2,20:2")
    assert m.reference(5.0) == pytest.approx((1.0, 0.2))
    assert m.reference(25.0) == pytest.approx((2.0, 0.0))
    assert Mission.parse("speed:0.2").reference(100.0) == (0.2, 0.0)
    with pytest.raises(ValueError, match="mission"):
        Mission.parse("speed:fast")


def test_request_is_the_drag_feedforward_at_the_reference_speed():
    p = VehicleParams()
    req = thrust_request(Mission.parse("speed:0.2"), VehicleState(0.0, 0.0, 0.2), p)
    assert req == pytest.approx(p.drag_gain * 0.04)


def test_constant_speed_mission_is_tracked(tmp_path):
    model = AnalyticModel("pdms-1-10")
    mission = Mission.parse("speed:0.25")
    records = run_closed_loop(mission, Selector(model, "gps"), ModelPlant(model, 0.01, 0.02, seed=3),
                              Weights(0.8, 0.0, 0.2), cycles=80)
    speeds = np.array([r.speed_m_s for r in records])
    assert abs(speeds[-20:].mean() - 0.25) < 0.01
    assert records[0].request_n > records[-1].request_n > 0  # accelerate, then hold against drag
    s = summary(records, mission)
    assert s["mean_measured_loss_thrust_n"] >= s["mean_predicted_loss_thrust_n"]  # noise only adds error
    paths = plot_run(records, mission, tmp_path)
    assert all(p.stat().st_size > 10_000 for p in paths)


def test_a_stop_mission_uses_backward_gaits():
    model = AnalyticModel("rigid")
    mission = Mission.parse("position:0:0,20:1.5,40:0")
    records = run_closed_loop(mission, Selector(model, "gps"), ModelPlant(model), Weights(0.9, 0.0, 0.1), 120)
    assert any(r.direction == 1 for r in records)
    assert abs(records[-1].position_m) < 0.3


def test_the_cli_refuses_to_fly_into_a_run_it_would_overwrite(tmp_path):
    import hashlib

    from click.testing import CliRunner

    from bench.cli import main

    args = ["closed-loop", "--plant", "analytic", "--cycles", "5", "--out", str(tmp_path / "run")]
    first = CliRunner().invoke(main, args)
    assert first.exit_code == 0, first.output
    before = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (tmp_path / "run").iterdir()}
    assert "cycles.csv" in before
    again = CliRunner().invoke(main, [*args[:-1], str(tmp_path / "run"), "--cycles", "7"])
    assert again.exit_code != 0
    assert "already holds a closed-loop run" in again.output and "cycles.csv" in again.output
    after = {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in (tmp_path / "run").iterdir()}
    assert after == before


def test_the_predicted_error_is_the_mean_absolute_miss_under_the_interval() -> None:
    from analysis.closed_loop.loop import expected_error

    rng = np.random.default_rng(0)
    for bias, sigma in ((0.0, 0.04), (0.05, 0.02), (-0.1, 0.3)):
        draws = np.abs(bias + sigma * rng.standard_normal(200_000))
        assert expected_error(np.array([bias]), np.array([sigma]))[0] == pytest.approx(draws.mean(), rel=0.01)
    assert expected_error(np.array([-0.2]), np.array([0.0]))[0] == pytest.approx(0.2)  # no interval: |bias|
