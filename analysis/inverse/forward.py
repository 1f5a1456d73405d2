"""What the inverse search needs of a forward model (a Protocol), an exact analytic stand-in, and a loader."""

from __future__ import annotations

import importlib
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class ForwardModel(Protocol):
    """A forward model: gaits (N, 5), columns GAIT_COLUMNS, -> (thrust_n, power_w), two (N,) arrays."""

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted cycle-mean thrust (N) and power (W) of each gait."""
        ...


#: per-material scales of the analytic model (guesses shaped after DESIGN.md section 4: max thrust ~1.2 / 2.1 /
#: 1.6 N, rigid fin the most power-hungry); they make the three "materials" differ, nothing more
ANALYTIC_MATERIALS: dict[str, tuple[float, float, float]] = {
    # material: (forward thrust gain N, backward thrust gain N, power gain W)
    "rigid": (1.1, 0.85, 5.5),
    "pdms-1-10": (1.9, 0.5, 5.0),
    "pdms-1-20": (1.45, 0.45, 4.8),
}


@dataclass(frozen=True)
class AnalyticModel:
    """A smooth closed-form thrust/power model of a flapping fin, for tests and the brute-force reference.

    Not physics: thrust ~ f^2 stroke^2 times a pitch bell (forward peak at 35 deg, backward at 30 deg) and an
    offset factor favouring negative offsets; power ~ f^3 (stroke^2 + 0.6 pitch^2) plus a small baseline that
    rises with frequency. Cheap and exact on any grid, so a search can be checked against a brute force.
    """

    material: str = "rigid"
    name: str = field(default="analytic", compare=False)

    def __post_init__(self) -> None:
        if self.material not in ANALYTIC_MATERIALS:
            known = sorted(ANALYTIC_MATERIALS)
            raise ValueError(f"unknown material {self.material!r}; the analytic model knows {known}")

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Thrust (N) and power (W) of each gait (N, 5)."""
        g = np.atleast_2d(np.asarray(gaits, float))
        f, s, p, o, d = g[:, 0], g[:, 1], g[:, 2], g[:, 3], g[:, 4]
        k_fwd, k_bwd, k_pow = ANALYTIC_MATERIALS[self.material]
        drive = (f / 2.0) ** 2 * (s / 40.0) ** 2
        phase = np.pi * (o + 22.5) / 67.5
        fwd = k_fwd * drive * np.sin(np.pi * np.minimum(p, 70.0) / 70.0) * (1.0 + 0.15 * np.cos(phase))
        bwd = -k_bwd * drive * np.sin(np.pi * np.minimum(p, 60.0) / 60.0) * (1.0 - 0.1 * np.cos(phase))
        thrust = np.where(d > 0.5, bwd, fwd)
        amp = (s / 40.0) ** 2 + 0.6 * (p / 40.0) ** 2
        power = 0.05 + 0.02 * f + k_pow * (f / 2.0) ** 3 * amp * (1.0 + 0.1 * np.sin(np.pi * o / 45.0))
        power = power * np.where(d > 0.5, 1.05, 1.0)
        return thrust, power

    def size_bytes(self) -> int:
        """Parameter memory: three floats."""
        return 24


def reachable_thrust(model: ForwardModel) -> tuple[float, float]:
    """(most backward, most forward) predicted thrust (N) over a coarse feasible table of both directions, of the
    gaits the search may choose (a risk.Guarded model: its trained directions and validity domain)."""
    from analysis.inverse.risk import for_search
    from analysis.inverse.space import coarse_table, make_gaits

    kin = coarse_table((11, 12, 12, 4))
    thrust = np.concatenate([for_search(model, make_gaits(kin, d))[0] for d in (0, 1)])
    if not np.isfinite(thrust).any():
        raise ValueError("no gait of the search table lies inside the model's validity domain; retrain the model")
    return float(np.nanmin(thrust)), float(np.nanmax(thrust))


class CountingModel:
    """Wraps a forward model and counts its batch calls and the gaits it evaluated."""

    def __init__(self, model: ForwardModel) -> None:
        self.model = model
        self.calls = 0
        self.gaits = 0

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Forwarded to the wrapped model, counted."""
        self.calls += 1
        self.gaits += len(gaits)
        return self.model.predict(gaits)


class TorchForward:
    """Adapter: analysis.models.predict.ForwardModel ((N, 2) float32 out) -> this Protocol (two float64 arrays)."""

    def __init__(self, loaded: object) -> None:
        self.loaded = loaded
        self.name = f"{getattr(loaded, 'family', 'torch')}"
        #: the family's row says its cost grows with the batch: the search de-duplicates large batches first
        #: (analysis.inverse.gps) and 'auto' Hooke-Jeeves takes the sequential form (analysis.inverse.search)
        self.dedupe_batches = bool(loaded.spec.batch_cost)  # type: ignore[attr-defined]
        #: the card's validity domain (trained directions, ranges, distance to data), None for an old card
        self.validity = getattr(loaded, "validity", None)
        if hasattr(loaded, "predict_sigma"):  # models with calibrated intervals (analysis.models: every family)
            self.predict_sigma = self._predict_sigma
        #: whether its sigma means anything: a card trained without a calibration predicts sigma 0
        #: (analysis.inverse.risk.has_intervals: --risk and --max-spread are refused on it)
        self.has_intervals = hasattr(loaded, "predict_sigma") and bool(getattr(loaded, "calibrated", False))
        #: (thrust, power) sigma when it is the same for every gait (a single model: q90 / 1.645, or 0 without a
        #: calibration), None when it follows the gait (an ensemble's spread): the search then needs no model call
        #: to report it (analysis.inverse.risk.constant_sigma)
        self.sigma_constant: tuple[float, float] | None = None
        if getattr(loaded, "members", 1) == 1 and hasattr(loaded, "predict_sigma"):
            const = getattr(loaded, "_sigma_const", None) if getattr(loaded, "calibrated", False) else (0.0, 0.0)
            if const is not None:
                self.sigma_constant = (float(const[0]), float(const[1]))

    def _predict_sigma(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Thrust, power and their calibrated sigmas (mean +- 1.645 sigma: the 90 % interval), one model call."""
        mean, sigma = self.loaded.predict_sigma(np.atleast_2d(gaits))  # type: ignore[attr-defined]
        return (mean[:, 0].astype(float), mean[:, 1].astype(float), sigma[:, 0].astype(float),
                sigma[:, 1].astype(float))

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Thrust (N) and power (W) of each gait (N, 5)."""
        out = self.loaded.predict(np.atleast_2d(gaits))  # type: ignore[attr-defined]
        return out[:, 0].astype(float), out[:, 1].astype(float)

    def size_bytes(self) -> int:
        """Bytes of parameters and buffers of the wrapped torch module."""
        net = self.loaded.net  # type: ignore[attr-defined]
        tensors = list(net.parameters()) + list(net.buffers())
        return int(sum(t.numel() * t.element_size() for t in tensors))


def load_forward_model(spec: str, material: str, family: str = "dnn") -> ForwardModel:
    """'analytic' -> AnalyticModel(material); otherwise `spec` is a MODELS directory (or a model card) read by
    analysis.models.predict (imported here only, so the analytic path never imports torch)."""
    if spec == "analytic":
        return AnalyticModel(material)
    try:
        predict_mod = importlib.import_module("analysis.models.predict")
    except ImportError as exc:
        raise RuntimeError(f"cannot load forward models from {spec!r}: analysis.models.predict is not "
                           f"available ({exc}); use 'analytic'") from None
    return TorchForward(predict_mod.ForwardModel.load(spec, material, family))
