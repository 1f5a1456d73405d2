"""Calibrated prediction intervals: split conformal regression on held-out gaits (the calibration gaits: by default a
seeded half of the paper's holdout, analysis.models.data.MaterialData.holdout_calibration).

An ensemble is calibrated on normalised residuals |y - mu| / (s + beta), s the spread (std across members) and beta
a floor per target (BETA_FRACTION of the median spread over the calibration gaits, so a gait where the members
happen to agree still gets an interval); the interval is mu +- q (s + beta). A single model is calibrated on
absolute residuals |y - mu|: a constant width mu +- q. q at confidence c is the split-conformal rule (the one
crepes.ConformalRegressor implements): the ceil(c (n + 1))-th smallest of the n calibration scores, infinite when n
is too small for c. crepes itself is not used: its 0.9.1 imports scikit-learn at import time (crepes.extras), which its
metadata does not declare and finbench does not otherwise need, for what is these few lines (docs/models.md).

The card stores the scores themselves (sorted, float32, base64: a few hundred numbers per target), so an interval
at any level is the same computation at load, and what they were made of (absolute residuals and spreads, in the
calibration gaits' order); q at CARD_LEVELS is also written out for people. docs/models.md,
"Prediction intervals".
"""

from __future__ import annotations

import base64
from dataclasses import dataclass
from typing import Any

import numpy as np

from analysis.models.base import TARGETS

#: the level `predict_sigma` is calibrated at, and the normal quantile that turns it into sigma
LEVEL = 0.9
Z90 = 1.6448536269514722
#: beta = this fraction of the median calibration spread (per target)
BETA_FRACTION = 1.0
#: levels written out in the card for people (any level is computed from the stored scores)
CARD_LEVELS = (0.5, 0.8, 0.9, 0.95)


def conformal_quantile(scores: np.ndarray, level: float) -> float:
    """The split-conformal quantile of `scores` at confidence `level`: the ceil(level (n + 1))-th smallest score;
    inf when there are too few scores for the level. (crepes writes the same rank as index int((1 - level)(n + 1))
    - 1 into the scores sorted descending, which float rounding moves by one where level (n + 1) is a whole
    number, e.g. 0.9 and n = 19; the rank here is rounded first.)"""
    s = np.sort(np.asarray(scores, np.float64))
    rank = int(np.ceil(round(level * (len(s) + 1), 9)))
    return float(s[rank - 1]) if 1 <= rank <= len(s) else float("inf")


def min_scores(level: float = LEVEL) -> int:
    """The fewest calibration scores that give a finite split-conformal quantile at `level` (9 at 90 %)."""
    n = 1
    while int(np.ceil(round(level * (n + 1), 9))) > n:
        n += 1
    return n


#: the fewest calibration gaits a card's 90 % intervals need; with fewer the card records why it has none
MIN_SCORES = min_scores(LEVEL)


def no_intervals(reason: str, fix: str, gaits: int, info: dict[str, Any]) -> dict[str, Any]:
    """The card's `calibration` section when the calibration gaits cannot give a finite 90 % interval: method
    'none', no scores, and why (`reason`, `fix`), so every later message about the missing intervals quotes it."""
    return {"version": 1, "method": "none", "gaits": int(gaits), "level": LEVEL, "needed": MIN_SCORES, **info,
            "reason": reason, "fix": fix}


def absence(card: dict[str, Any]) -> tuple[str, str]:
    """(why, fix) of a card without prediction intervals, for messages: format 1, --calibration none, or too few
    calibration gaits (the reason its calibration section records; older cards: what their settings say)."""
    c = card.get("calibration")
    if card.get("format_version", 1) < 2:
        return "card format 1 has no calibration", "retrain with `finbench train` to get them"
    if isinstance(c, dict) and c.get("method") == "none":
        return str(c.get("reason") or "too few calibration gaits"), str(c.get("fix") or "record more gaits")
    if isinstance(c, dict):  # an older card with a calibration too small for a finite 90 % quantile
        return (f"its calibration holds {c.get('gaits')} gaits, a 90 % interval needs at least {MIN_SCORES}",
                "record more gaits, or retrain with --calibration random keeping at least "
                f"{MIN_SCORES} calibration gaits")
    if ((card.get("training") or {}).get("cal_scheme") or "none") == "none":
        return ("trained without a calibration split (--calibration none)",
                "retrain with `finbench train` (without --calibration none) to get them")
    return ("too few gaits or trained levels for a calibration (no calibration gaits or folds)",
            f"record more gaits, or retrain with --calibration random keeping at least {MIN_SCORES} calibration gaits")


def encode_f32(a: np.ndarray) -> str:
    """A 1-D array as base64 of little-endian float32 (the card's compact number lists)."""
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def decode_f32(s: str) -> np.ndarray:
    """The inverse of encode_f32, as float64."""
    return np.frombuffer(base64.b64decode(s), dtype="<f4").astype(np.float64)


def fit_calibration(y: np.ndarray, mu: np.ndarray, spread: np.ndarray | None, info: dict[str, Any]) -> dict[str, Any]:
    """The card's `calibration` section from the calibration gaits: targets y (n, 2), predictions mu (n, 2) and,
    for an ensemble, the spread (n, 2). `info` (split scheme, seed, fraction) is recorded beside it."""
    y, mu = np.asarray(y, np.float64), np.asarray(mu, np.float64)
    res = np.abs(y - mu)
    if spread is not None:
        s = np.asarray(spread, np.float64)
        beta = BETA_FRACTION * np.median(s, axis=0) if len(s) else np.zeros(len(TARGETS))
        beta = np.maximum(beta, 1e-9)
        scores = res / (s + beta)
        method = "normalised"
    else:
        beta = np.zeros(len(TARGETS))
        scores = res
        method = "absolute"
    per: dict[str, Any] = {}
    for k, name in enumerate(TARGETS):
        sc = np.sort(scores[:, k].astype(np.float32))
        per[name] = {
            "beta": float(beta[k]),
            # informational levels too high for n scores are null, not Infinity (standard JSON for other tools);
            # the 90 % level is the one read back (Calibration.from_card) and is finite by MIN_SCORES
            "q": {f"{lv:g}": _json_number(conformal_quantile(sc, lv), lv) for lv in CARD_LEVELS},
            "scores_f32_b64": encode_f32(sc),
            # what the scores were made of (calibration gaits' order), so a different normalisation can be
            # studied from the card alone
            "abs_residuals_f32_b64": encode_f32(res[:, k]),
        }
        if spread is not None:
            per[name]["spreads_f32_b64"] = encode_f32(s[:, k])
    return {"version": 1, "method": method, "rule": "ceil(level (n + 1))-th smallest score", "gaits": int(len(y)),
            "level": LEVEL, **info, "targets": per}


def _json_number(q: float, level: float) -> float | None:
    """A quantile for the card: null where it is infinite at an informational level (not the 90 % one)."""
    return q if np.isfinite(q) or abs(level - LEVEL) < 1e-12 else None


@dataclass(frozen=True)
class Calibration:
    """A loaded calibration: per target the scores, beta and q90; `half_width(spread, level)` and `sigma_scale`."""

    normalised: bool
    scores: tuple[np.ndarray, ...]  # per target, sorted
    beta: np.ndarray  # (2,)
    q90: np.ndarray  # (2,)
    gaits: int

    @classmethod
    def from_card(cls, card: dict[str, Any]) -> Calibration | None:
        """The card's calibration; None when it has none (format 1, trained without a calibration split, too few
        calibration gaits: method 'none', or an older card whose 90 % quantile is infinite; `absence` says why)."""
        c = card.get("calibration")
        if not c or c.get("method") == "none":
            return None
        per = [c["targets"][name] for name in TARGETS]
        q90 = np.array([p["q"]["0.9"] for p in per], np.float64)
        if not np.isfinite(q90).all():
            return None
        scores = tuple(np.sort(decode_f32(p["scores_f32_b64"])) for p in per)
        return cls(c["method"] == "normalised", scores, np.array([p["beta"] for p in per], np.float64), q90,
                   int(c["gaits"]))

    def q(self, level: float) -> np.ndarray:
        """(2,) the conformal quantile of the scores at `level` per target (q90 stored, others computed)."""
        if abs(level - LEVEL) < 1e-12:
            return self.q90
        return np.array([conformal_quantile(s, level) for s in self.scores])


class UncalibratedError(ValueError):
    """A model without a calibration (a format-1 card, or trained with no calibration split) asked for intervals;
    the message names the card and the fix."""
