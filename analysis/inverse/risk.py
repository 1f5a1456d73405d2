"""The search's view of a forward model: where it may search (the model's validity domain and trained directions),
what a gait risks (the calibrated spread), and which gaits a power ceiling rules out.

A gait outside the feasible set is given a NaN thrust, so its loss is +inf everywhere the search compares losses;
the risk-weighted loss (docs/inverse.md, "Risk") is |T* - T| + kappa sigma_T for the thrust term and
P + kappa sigma_P for the power term: the search sees the power's upper bound as its power and the thrust made
pessimistic towards the target (`pessimistic`), which gives exactly that loss for any target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

#: sigma multiple of the two-sided 90 % interval (the models' sigma is calibrated so that mean +- Z90 sigma is it)
Z90 = 1.6448536269514722


class NoFeasibleGait(ValueError):
    """No gait inside the feasible set can serve the request; the message names the limit and the fix."""


@dataclass(frozen=True)
class Risk:
    """Risk settings of a search: kappa (sigma units added to L_T and to the power), the largest thrust sigma a
    chosen gait may have (N), the power ceiling judged on the 90 % upper bound (W), and whether the model's
    validity domain and trained directions bound the search (default: yes)."""

    kappa: float = 0.0
    max_spread_n: float = math.inf
    max_power_w: float = math.inf
    domain: bool = True

    def __post_init__(self) -> None:
        if not (math.isfinite(self.kappa) and self.kappa >= 0):
            raise ValueError(f"--risk (kappa) must be a non-negative number, got {self.kappa}")
        if not self.max_spread_n > 0:
            raise ValueError(f"--max-spread must be a positive thrust spread in N, got {self.max_spread_n}")
        if not self.max_power_w > 0:
            raise ValueError(f"--max-power must be a positive power in W, got {self.max_power_w}")

    @property
    def neutral(self) -> bool:
        """True when the settings change nothing for a model without spread or domain."""
        return self.kappa == 0 and math.isinf(self.max_spread_n) and math.isinf(self.max_power_w)


class NoIntervals(ValueError):
    """Risk settings that need prediction intervals asked of a model that has none; the message names the fix."""


def has_intervals(model: Any) -> bool:
    """True when the model gives calibrated prediction intervals (a sigma that is not 0 by construction): False for
    the analytic model and for a card trained without a calibration (analysis.models: `calibrated` False)."""
    if isinstance(model, Guarded):
        model = model.model
    flag = getattr(model, "has_intervals", None)
    return bool(flag) if flag is not None else hasattr(model, "predict_sigma")


def check_intervals(model: Any, risk: Risk, name: str) -> str | None:
    """Refuse (NoIntervals, one line) kappa > 0 or a spread limit on a model without intervals, where they would
    change nothing; for a power ceiling on such a model, the note to print: it is judged on the mean power (sigma
    0), not on the 90 % upper bound. None when there is nothing to say."""
    if has_intervals(model):
        return None
    if risk.kappa > 0 or math.isfinite(risk.max_spread_n):
        fix = ("the analytic stand-in has no sigma: give a MODELS directory trained with them"
               if name.startswith("analytic")
               else "retrain with `finbench train DATASET --calibration holdout` (or planes, random)")
        raise NoIntervals(f"--risk/--max-spread need a model with prediction intervals; {name} has none ({fix}); "
                          "or leave them out")
    if math.isfinite(risk.max_power_w):
        return (f"note: {name} has no prediction intervals: --max-power {risk.max_power_w:g} W is judged on the "
                "predicted mean power, not on its 90 % upper bound")
    return None


def validity_of(model: Any) -> Any | None:
    """The model's validity domain (analysis.models: `.directions`, `.inside`, `.known`), None when it has none."""
    v = getattr(model, "validity", None)
    return v if v is not None and getattr(v, "known", True) else None


def trained_directions(model: Any) -> tuple[int, ...]:
    """The directions the model was trained on (both when it does not say)."""
    v = validity_of(model)
    return tuple(int(d) for d in v.directions) if v is not None else (0, 1)


def predict_sigma(model: Any, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(thrust, power, thrust sigma, power sigma) in one model call; sigma 0 for models without intervals."""
    if hasattr(model, "predict_sigma"):
        t, p, st, sp = model.predict_sigma(gaits)
        return (np.asarray(t, float), np.asarray(p, float), np.asarray(st, float), np.asarray(sp, float))
    t, p = model.predict(gaits)
    t, p = np.asarray(t, float), np.asarray(p, float)
    return t, p, np.zeros_like(t), np.zeros_like(p)


def constant_sigma(model: Any) -> tuple[float, float] | None:
    """(thrust, power) sigma when the model's sigma is the same for every gait (a single model; 0 for a model
    without intervals), None when it follows the gait (an ensemble's spread)."""
    if isinstance(model, Guarded):
        model = model.model
    if not hasattr(model, "predict_sigma"):
        return (0.0, 0.0)
    return getattr(model, "sigma_constant", None)


class Guarded:
    """A forward model with a Risk: `assess` gives what the search compares; `predict` stays the model's own."""

    def __init__(self, model: Any, risk: Risk) -> None:
        self.model, self.risk = model, risk
        self.name = getattr(model, "name", type(model).__name__)
        self.dedupe_batches = bool(getattr(model, "dedupe_batches", False))
        self.validity = validity_of(model) if risk.domain else None
        self.directions = trained_directions(model) if risk.domain else (0, 1)
        #: the search needs the sigmas only when the risk settings use them (kappa or a limit): otherwise the
        #: model's plain mean is enough (the single DNN's fast path; an ensemble skips its spread)
        self.uses_sigma = not risk.neutral
        self._one_direction = float(self.directions[0]) if len(set(self.directions)) == 1 else None

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The model's mean thrust and power (no risk applied)."""
        return self.model.predict(gaits)

    def predict_sigma(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The model's means and sigmas."""
        return predict_sigma(self.model, gaits)

    def excluded(self, gaits: np.ndarray, power: np.ndarray, sigma_t: np.ndarray, sigma_p: np.ndarray) -> np.ndarray:
        """Gaits the search may not choose: an untrained direction, outside the validity domain, a thrust sigma
        over the limit, or a power upper bound (90 %) over the ceiling."""
        g = np.atleast_2d(gaits)
        if self.validity is not None:  # its inside() checks the trained directions too
            out = ~np.asarray(self.validity.inside(g), bool)
        elif self._one_direction is not None:
            out = g[:, 4] != self._one_direction
        else:
            out = ~np.isin(g[:, 4], self.directions)
        if math.isfinite(self.risk.max_spread_n):
            out |= sigma_t > self.risk.max_spread_n
        if math.isfinite(self.risk.max_power_w):
            out |= power + Z90 * sigma_p > self.risk.max_power_w
        return out

    def assess(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(thrust mean, power for the loss = P + kappa sigma_P, thrust penalty kappa sigma_T, excluded) per gait."""
        return self.assess_described(gaits)[:4]  # type: ignore[return-value]

    def assess_described(self, gaits: np.ndarray, describe: bool = False) -> tuple[np.ndarray, ...]:
        """`assess`, and with `describe` also (N, 4) [mean thrust, mean power, sigma_T, sigma_P] from the same model
        call, so the search can report its pick without another call (an ensemble's spread costs one std over its
        members' outputs, which the call computes anyway)."""
        if describe:
            t, p, st, sp = predict_sigma(self.model, gaits)
            k = self.risk.kappa
            desc = np.column_stack([t, p, st, sp])
            if not self.uses_sigma:
                zero = np.zeros_like(t)
                return t, p, zero, self.excluded(gaits, p, zero, zero), desc
            return t, p + k * sp, k * st, self.excluded(gaits, p, st, sp), desc
        if not self.uses_sigma:
            t, p = self.model.predict(gaits)
            t, p = np.asarray(t, float), np.asarray(p, float)
            zero = np.zeros_like(t)
            return t, p, zero, self.excluded(gaits, p, zero, zero)
        t, p, st, sp = predict_sigma(self.model, gaits)
        k = self.risk.kappa
        return t, p + k * sp, k * st, self.excluded(gaits, p, st, sp)


def assess(model: Any, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(thrust, power for the loss, thrust penalty, excluded) of gaits: a Guarded model's assessment, or a plain
    model's predictions with no penalty and nothing excluded."""
    if isinstance(model, Guarded):
        return model.assess(gaits)
    t, p = model.predict(gaits)
    t = np.asarray(t, float)
    return t, np.asarray(p, float), np.zeros_like(t), np.zeros(len(t), bool)


def for_search(model: Any, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(thrust, power, thrust penalty) of gaits as the search compares them: excluded gaits get a NaN thrust."""
    t, p, pen, out = assess(model, gaits)
    return (np.where(out, np.nan, t) if out.any() else t), p, pen


def for_search_described(model: Any, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                  np.ndarray | None]:
    """`for_search` and, for a Guarded model, each gait's (N, 4) [mean thrust, mean power, sigma_T, sigma_P] from
    the same call (None for a plain model: its predictions are its description)."""
    if not isinstance(model, Guarded):
        t, p, pen = for_search(model, gaits)
        return t, p, pen, None
    t, p, pen, out, desc = model.assess_described(gaits, describe=True)
    return (np.where(out, np.nan, t) if out.any() else t), p, pen, desc


def pessimistic(thrust: np.ndarray, penalty: np.ndarray, target: np.ndarray | float) -> np.ndarray:
    """The thrust moved `penalty` away from the target: |target - result| = |target - thrust| + penalty."""
    away = np.where(np.asarray(target) >= thrust, -1.0, 1.0)
    return thrust + away * penalty
