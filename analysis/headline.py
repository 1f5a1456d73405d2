"""The paper's headline, (0.8, 0, 0.2) against (1, 0, 0), from the forward models and measured on a device.

For one material, a request sequence (analysis.sweep.request_set) is flown with each weight: the selector picks a
gait per request from the forward models (the chosen gait is the next decision's current gait, as in the sweep).
Model only: L_T = |T_req - T_pred| and P_pred. Against a device (HIL, `DevicePlant`): every chosen gait also runs one
cycle on the device and the measured L_T = |T_req - T_meas| and P_meas come beside the predicted ones. Statistics
over the requests after the first REQUESTS_DROPPED. Thrust loss added = L_T(0.8, 0, 0.2) - L_T(1, 0, 0); power
saved = P(1, 0, 0) - P(0.8, 0, 0.2), in W and % of P(1, 0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.closed_loop.loop import Plant
from analysis.inverse.losses import Weights
from analysis.inverse.search import Selector
from analysis.sweep import REQUESTS_DROPPED, REST_GAIT

HEADLINE_WEIGHTS = (Weights(0.8, 0.0, 0.2), Weights(1.0, 0.0, 0.0))


@dataclass(frozen=True)
class Flight:
    """Means over one request sequence at one weight: predicted, and measured where a plant ran the gaits."""

    weights: tuple[float, float, float]
    requests: int
    predicted_loss_thrust_n: float
    predicted_power_w: float
    measured_loss_thrust_n: float | None
    measured_power_w: float | None


def fly(selector: Selector, requests: np.ndarray, weights: Weights, plant: Plant | None = None,
        seed: int = 0) -> Flight:
    """Flies the request sequence at `weights`; with a plant, each chosen gait also runs one cycle on it."""
    gait = np.array(REST_GAIT, float)
    pred_lt, pred_p, meas_lt, meas_p = [], [], [], []
    for j, target in enumerate(np.asarray(requests, float)):
        res = selector.select(gait, float(target), weights, seed + j)
        gait = res.gait
        measured = plant.run_cycle(gait) if plant is not None else None
        if j < REQUESTS_DROPPED:
            continue
        pred_lt.append(res.loss_thrust)
        pred_p.append(res.power_w)
        if measured is not None:
            meas_lt.append(abs(float(target) - measured[0]))
            meas_p.append(measured[1])
    w = (weights.thrust, weights.kinematic, weights.power)
    return Flight(w, len(pred_lt), float(np.mean(pred_lt)), float(np.mean(pred_p)),
                  float(np.mean(meas_lt)) if meas_lt else None, float(np.mean(meas_p)) if meas_p else None)


def compare(a: Flight, b: Flight) -> dict[str, float | None]:
    """(0.8, 0, 0.2) = a against (1, 0, 0) = b: thrust loss added and power saved, predicted and measured."""
    out: dict[str, float | None] = {
        "predicted_thrust_loss_added_n": a.predicted_loss_thrust_n - b.predicted_loss_thrust_n,
        "predicted_power_saved_w": b.predicted_power_w - a.predicted_power_w,
        "predicted_power_saved_pct": 100 * (b.predicted_power_w - a.predicted_power_w) / b.predicted_power_w,
        "predicted_power_at_1_0_0_w": b.predicted_power_w, "predicted_power_at_08_0_02_w": a.predicted_power_w,
    }
    if a.measured_loss_thrust_n is not None and b.measured_loss_thrust_n is not None:
        assert a.measured_power_w is not None and b.measured_power_w is not None
        out.update({
            "measured_thrust_loss_added_n": a.measured_loss_thrust_n - b.measured_loss_thrust_n,
            "measured_power_saved_w": b.measured_power_w - a.measured_power_w,
            "measured_power_saved_pct": 100 * (b.measured_power_w - a.measured_power_w) / b.measured_power_w,
            "measured_power_at_1_0_0_w": b.measured_power_w, "measured_power_at_08_0_02_w": a.measured_power_w,
            "measured_loss_thrust_at_1_0_0_n": b.measured_loss_thrust_n,
            "measured_loss_thrust_at_08_0_02_n": a.measured_loss_thrust_n,
        })
    out["predicted_loss_thrust_at_1_0_0_n"] = b.predicted_loss_thrust_n
    out["predicted_loss_thrust_at_08_0_02_n"] = a.predicted_loss_thrust_n
    return out


def headline(selector: Selector, requests: np.ndarray, plants: tuple[Plant, Plant] | None = None,
             seed: int = 0) -> dict[str, float | None]:
    """Both headline weights over the same requests (each on its own plant, if given, so neither inherits the
    other's device state); the comparison of `compare`. Two fin-sims open together trip the idle one's watchdog
    (its host stays silent past the grace): open one per weight in turn and use fly + compare instead."""
    a, b = (fly(selector, requests, w, None if plants is None else plants[i], seed)
            for i, w in enumerate(HEADLINE_WEIGHTS))
    return compare(a, b)
