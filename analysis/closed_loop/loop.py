"""The closed loop, one flap cycle at a time: request -> inverse -> plant (model or device) -> vehicle."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Protocol

import numpy as np

from analysis.closed_loop.controller import DEFAULT_GAINS, ControllerGains, Mission, thrust_request
from analysis.closed_loop.vehicle import DEFAULT_VEHICLE, VehicleParams, VehicleState, step
from analysis.inverse.forward import ForwardModel
from analysis.inverse.losses import Weights
from analysis.inverse.risk import Z90
from analysis.inverse.search import Selector


class Plant(Protocol):
    """Runs one flap cycle of a gait (5,) and returns the measured cycle-mean thrust (N) and power (W)."""

    def run_cycle(self, gait: np.ndarray) -> tuple[float, float]:
        """Measured (thrust_n, power_w) of one cycle of `gait`."""
        ...


class ModelPlant:
    """A forward model as the plant, optionally with seeded Gaussian measurement noise (N and W)."""

    def __init__(self, model: ForwardModel, thrust_noise_n: float = 0.0, power_noise_w: float = 0.0,
                 seed: int = 0) -> None:
        self.model = model
        self.noise = (thrust_noise_n, power_noise_w)
        self.rng = np.random.default_rng(seed)

    def run_cycle(self, gait: np.ndarray) -> tuple[float, float]:
        """The model's prediction plus noise."""
        thrust, power = self.model.predict(np.asarray(gait, float)[None])
        return (float(thrust[0] + self.noise[0] * self.rng.standard_normal()),
                float(power[0] + self.noise[1] * self.rng.standard_normal()))


@dataclass(frozen=True)
class CycleRecord:
    """What happened in one cycle: the request, the chosen gait, predicted vs measured, losses, vehicle state."""

    cycle: int
    t_s: float
    request_n: float
    frequency_hz: float
    stroke_amplitude_deg: float
    pitch_amplitude_deg: float
    stroke_pitch_offset_deg: float
    direction: int
    predicted_thrust_n: float
    predicted_power_w: float
    measured_thrust_n: float
    measured_power_w: float
    loss_thrust: float
    loss_kinematic: float
    loss_power: float
    measured_loss_thrust: float
    reference: float
    position_m: float
    speed_m_s: float
    evaluations: int
    #: the decision's 90 % prediction interval (mean +- 1.645 sigma; the mean itself when the model gives none)
    predicted_thrust_lo_n: float = float("nan")
    predicted_thrust_hi_n: float = float("nan")
    predicted_power_lo_w: float = float("nan")
    predicted_power_hi_w: float = float("nan")
    inside_domain: bool = True

    def as_dict(self) -> dict[str, float | int]:
        """Plain dict (a CSV/JSON row)."""
        return asdict(self)


def run_closed_loop(mission: Mission, selector: Selector, plant: Plant, weights: Weights, cycles: int,
                    vehicle: VehicleParams = DEFAULT_VEHICLE, gains: ControllerGains = DEFAULT_GAINS,
                    initial_gait: np.ndarray | None = None, seed: int = 0,
                    on_cycle: Callable[[CycleRecord], None] | None = None) -> list[CycleRecord]:
    """Fly `cycles` flap cycles of the mission; each cycle lasts 1/f of the gait chosen for it (no clock read)."""
    gait = np.array([1.0, 0.0, 0.0, 0.0, 0.0]) if initial_gait is None else np.asarray(initial_gait, float)
    state = VehicleState()
    records: list[CycleRecord] = []
    for k in range(cycles):
        request = thrust_request(mission, state, vehicle, gains)
        res = selector.select(gait, request, weights, seed + k)
        thrust, power = plant.run_cycle(res.gait)
        ref, _ = mission.reference(state.t_s)
        (t_lo, t_hi), (p_lo, p_hi) = res.interval()
        rec = CycleRecord(
            k, state.t_s, request, *(float(v) for v in res.gait[:4]), int(res.gait[4]), res.thrust_n, res.power_w,
            thrust, power, res.loss_thrust, res.loss_kinematic, res.loss_power, abs(request - thrust), ref,
            state.position_m, state.speed_m_s, res.evaluations, t_lo, t_hi, p_lo, p_hi, res.inside,
        )
        records.append(rec)
        if on_cycle is not None:
            on_cycle(rec)
        state = step(vehicle, state, thrust, 1.0 / res.gait[0])
        gait = res.gait
    return records


def expected_error(bias: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """E|X| for X ~ N(bias, sigma^2) (the folded normal's mean): the thrust error a model with intervals predicts
    for a cycle whose predicted thrust misses the request by `bias`; |bias| where sigma is 0 or unknown."""
    from scipy.stats import norm

    b, s = np.abs(np.asarray(bias, float)), np.nan_to_num(np.asarray(sigma, float))
    safe = np.where(s > 0, s, 1.0)
    folded = safe * np.sqrt(2 / np.pi) * np.exp(-0.5 * (b / safe) ** 2) + b * (1 - 2 * norm.cdf(-b / safe))
    return np.where(s > 0, folded, b)


def summary(records: list[CycleRecord], mission: Mission) -> dict[str, float]:
    """Means of the predicted and measured thrust losses, the thrust error the model's 90 % intervals predict
    (expected_error: 0 width for a model without intervals gives the predicted loss), L_K, L_P, and the last
    cycle's tracking error."""
    arr = {k: np.array([getattr(r, k) for r in records]) for k in
           ("loss_thrust", "measured_loss_thrust", "loss_kinematic", "loss_power", "measured_power_w",
            "predicted_thrust_n", "request_n", "predicted_thrust_lo_n", "predicted_thrust_hi_n")}
    last = records[-1]
    err = last.reference - (last.position_m if mission.kind == "position" else last.speed_m_s)
    return {
        "cycles": float(len(records)),
        "mean_predicted_loss_thrust_n": float(arr["loss_thrust"].mean()),
        "mean_measured_loss_thrust_n": float(arr["measured_loss_thrust"].mean()),
        "mean_predicted_error_thrust_n": float(expected_error(
            arr["predicted_thrust_n"] - arr["request_n"],
            (arr["predicted_thrust_hi_n"] - arr["predicted_thrust_lo_n"]) / (2 * Z90)).mean()),
        "mean_loss_kinematic": float(arr["loss_kinematic"].mean()),
        "mean_predicted_power_w": float(arr["loss_power"].mean()),
        "mean_measured_power_w": float(arr["measured_power_w"].mean()),
        "final_reference_error": float(err),
        "duration_s": float(last.t_s),
    }
