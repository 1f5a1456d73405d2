"""Two simulated fins (different materials and node ids) on one slcan bus, each with its own selector and gait."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.closed_loop.controller import Mission
from analysis.closed_loop.multi_fin import Fin, run_multi_fin
from analysis.inverse.forward import AnalyticModel
from analysis.inverse.losses import Weights
from analysis.inverse.search import Selector
from bench.device import Device
from bench.transport.can_sim import FinBus

pytestmark = pytest.mark.usefixtures("fin_sim")


def test_two_fins_on_one_bus_fly_their_own_gaits() -> None:
    materials = {1: "pdms-1-10", 2: "rigid"}
    with FinBus({n: (mat, n) for n, mat in materials.items()}, fd=True, grace_ms=120_000) as bus:
        devices = {n: Device.open(bus.url(n)) for n in materials}
        try:
            fins = [Fin(n, mat, devices[n], Selector(AnalyticModel(mat)), np.array([1.0, 20.0, 20.0, 0.0, 0.0]))
                    for n, mat in materials.items()]
            records = run_multi_fin(Mission.parse("speed:0.2"), fins, Weights(0.8, 0.1, 0.1), cycles=2)
        finally:
            for d in devices.values():
                d.close()
    assert [r.node for r in records] == [1, 2, 1, 2]
    assert {r.material for r in records} == {"pdms-1-10", "rigid"}
    by_node = {n: [r for r in records if r.node == n] for n in materials}
    assert by_node[1][0].gait != by_node[2][0].gait  # each selector picks for its own material
    assert all(r.measured_power_w > 0 and np.isfinite(r.measured_thrust_n) for r in records)
    assert devices[1].info.device_id.startswith("n01-") and devices[2].info.device_id.startswith("n02-")
