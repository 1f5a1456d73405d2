"""DevicePlant against real fin-sim: a new gait every measured cycle, SIM_TRUTH per cycle, a closed loop on sim://."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.closed_loop.controller import Mission
from analysis.closed_loop.device_plant import DevicePlant
from analysis.closed_loop.loop import run_closed_loop
from analysis.inverse import Selector, Weights
from analysis.inverse.forward import AnalyticModel
from bench.transport import fin_sim_path
from protocol.messages import Event, EventKind

pytestmark = pytest.mark.skipif(not fin_sim_path().exists(), reason="fin-sim not built (make -C firmware host)")


def _gaits(n: int) -> list[np.ndarray]:
    """A different gait every cycle: frequency, amplitudes and offset vary, and the direction alternates."""
    freqs, strokes = (0.75, 1.0, 1.5, 2.0), (20.0, 30.0, 40.0)
    return [np.array([freqs[k % 4], strokes[k % 3], 25.0 + 5 * (k % 2), (-22.5, 0.0, 22.5)[k % 3], k % 2])
            for k in range(n)]


def test_a_new_gait_every_cycle_is_measured_in_the_cycle_that_ran_it():
    started: list[int] = []

    def on_frame(r):  # noqa: ANN001, ANN202 - the plant's frame hook
        m = r.message
        if isinstance(m, Event) and m.kind == EventKind.GAIT_STARTED:
            started.append(m.cycle)

    gaits = _gaits(24)
    with DevicePlant.open("sim://rigid?seed=5", on_frame=on_frame) as plant:
        results = [plant.run_cycle(g) for g in gaits]
        cycles = list(plant.cycles)
    assert plant.nacks == 0
    assert len(cycles) == len(gaits)
    index = [c.device_cycle for c in cycles]
    assert index[0] == 1 and all(b > a for a, b in zip(index, index[1:], strict=False))
    # each change took effect at the cycle the plant measured (GAIT_STARTED names it), one hold cycle between
    assert started[0] == 0 and started[1:] == index[1:]
    assert [c.hold_cycles for c in cycles[1:]] == [1] * (len(gaits) - 1)
    for g, c, (thrust, power) in zip(gaits, cycles, results, strict=True):
        assert c.gait == tuple(float(v) for v in g[:4]) + (int(g[4]),)
        # samples: one cycle at 1 kHz (the first quarter blends from the previous frequency)
        assert 0.7 * 1000 / g[0] < c.samples < 1.3 * 1000 / g[0]
        assert c.truth_thrust_n is not None and c.truth_power_w is not None
        assert abs(thrust - c.truth_thrust_n) < 0.08
        assert abs(power - c.truth_power_w) < 0.1 * c.truth_power_w + 0.05
    # SIM_TRUTH refers to the gait of its cycle: the rigid fin pushes backwards on backward gaits (the faster ones)
    fwd = [c.truth_thrust_n for g, c in zip(gaits, cycles, strict=True) if g[4] == 0 and g[0] >= 1.5]
    bwd = [c.truth_thrust_n for g, c in zip(gaits, cycles, strict=True) if g[4] == 1 and g[0] >= 1.5]
    assert min(fwd) > 0.1 and max(bwd) < -0.1


def test_a_speed_mission_closes_the_loop_through_the_simulated_bench():
    model = AnalyticModel("pdms-1-10")
    mission = Mission.parse("speed:0.2")
    with DevicePlant.open("sim://pdms-1-10?seed=2") as plant:
        records = run_closed_loop(mission, Selector(model, "gps"), plant, Weights(0.8, 0.0, 0.2), cycles=60)
        cycles = list(plant.cycles)
    assert plant.nacks == 0
    assert len(records) == len(cycles) == 60
    assert [c.device_cycle for c in cycles] == sorted({c.device_cycle for c in cycles})
    # the measured thrust moved the vehicle: the speed settles on the reference despite the model's error
    speeds = np.array([r.speed_m_s for r in records[-15:]])
    assert abs(speeds.mean() - 0.2) < 0.03
    # at steady speed the request is nearly constant and the measured thrust follows it, within the analytic
    # stand-in's bias against the simulated physics (measured: ~0.07 N low at 0.23 N requested)
    req = np.array([r.request_n for r in records[-15:]])
    meas = np.array([r.measured_thrust_n for r in records[-15:]])
    assert req.std() < 0.05
    assert abs(meas.mean() - req.mean()) < 0.1
    assert meas.std() < 0.05
    assert all(r.measured_thrust_n == c.thrust_n for r, c in zip(records, cycles, strict=True))
