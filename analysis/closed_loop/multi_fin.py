"""Several fins on one CAN bus: one vehicle, each fin node with its own material, selector and gait per cycle.

Each decision splits the controller's thrust request over the fins, each fin's inverse selector picks its gait,
every node flies one cycle of it (SET_GAIT + START on its own can:// link, all on one shared bus), and the cycle
summaries come back per node (SIM_TRUTH on the simulated bench: true cycle-mean thrust and power). Lockstep
pacing makes the order in which the nodes are read irrelevant: a node not read simply waits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.closed_loop.controller import DEFAULT_GAINS, ControllerGains, Mission, thrust_request
from analysis.closed_loop.vehicle import DEFAULT_VEHICLE, VehicleParams, VehicleState, step
from analysis.inverse.losses import Weights
from analysis.inverse.search import Selector
from domain.gait import Gait
from protocol import messages as m


@dataclass
class Fin:
    """One fin node: its node id and material, its open Device (bench.device.Device) and its selector."""

    node: int
    material: str
    device: object
    selector: Selector
    gait: np.ndarray


@dataclass(frozen=True)
class FinCycle:
    """One node's cycle: request share, chosen gait, predicted and measured (cycle summary) thrust and power."""

    cycle: int
    node: int
    material: str
    request_n: float
    gait: tuple[float, ...]
    predicted_thrust_n: float
    measured_thrust_n: float
    measured_power_w: float


def fly_one_cycle(device: object, gait: np.ndarray, timeout: float = 30.0) -> tuple[float, float]:
    """SET_GAIT (1 cycle) + START on one node; the SIM_TRUTH of its steady cycle as (thrust_n, power_w)."""
    device.request(Gait.from_row(gait).set_gait(1))  # type: ignore[attr-defined]
    device.request(m.Start())  # type: ignore[attr-defined]
    truth = None
    for frame in device.frames(timeout=timeout):  # type: ignore[attr-defined]
        if frame.name == "SIM_TRUTH" and frame.message.cycle == 1:
            truth = frame.message
        if frame.name == "EVENT" and frame.message.kind == m.EventKind.GAIT_DONE:
            break
    if truth is None:
        raise RuntimeError(f"no cycle summary (SIM_TRUTH) came back from {device.link.url}")  # type: ignore[attr-defined]
    return float(truth.thrust_n), float(truth.power_w)


def run_multi_fin(mission: Mission, fins: list[Fin], weights: Weights, cycles: int,
                  vehicle: VehicleParams = DEFAULT_VEHICLE, gains: ControllerGains = DEFAULT_GAINS,
                  seed: int = 0) -> list[FinCycle]:
    """Fly `cycles` decisions; the vehicle moves by the sum of the fins' measured thrust over the longest cycle."""
    state = VehicleState()
    out: list[FinCycle] = []
    for k in range(cycles):
        request = thrust_request(mission, state, vehicle, gains)
        share = request / len(fins)
        chosen = []
        for fin in fins:
            res = fin.selector.select(fin.gait, share, weights, seed + k)
            fin.gait = res.gait
            chosen.append(res)
        total, longest = 0.0, 0.0
        for fin, res in zip(fins, chosen, strict=True):
            thrust, power = fly_one_cycle(fin.device, res.gait)
            total += thrust
            longest = max(longest, 1.0 / float(res.gait[0]))
            out.append(FinCycle(k, fin.node, fin.material, share, tuple(float(v) for v in res.gait),
                                float(res.thrust_n), thrust, power))
        state = step(vehicle, state, total, longest)
    return out
