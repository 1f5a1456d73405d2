"""Forward models gait -> (thrust, power): the paper's six families, training, artifacts, prediction, evaluation."""

from __future__ import annotations

from typing import Any

from analysis.models.base import ForwardNet
from analysis.models.neural import CNN, DNN, LSTM, MLP
from analysis.models.polynomial import Polynomial

#: the paper's six families, in the order of its table (reduced-order first)
FAMILIES = ("linear", "quartic", "mlp", "cnn", "dnn", "lstm")
POLYNOMIAL_FAMILIES = ("linear", "quartic")


def build(family: str, **architecture: Any) -> ForwardNet:
    """A fresh (untrained) model of `family`; `architecture` overrides the defaults (see each class)."""
    if family == "linear":
        return Polynomial(degree=1)
    if family == "quartic":
        return Polynomial(degree=4)
    classes: dict[str, type[ForwardNet]] = {"mlp": MLP, "cnn": CNN, "dnn": DNN, "lstm": LSTM}
    if family not in classes:
        raise ValueError(f"unknown model family {family!r}; choose one of {', '.join(FAMILIES)}")
    return classes[family](**architecture)


__all__ = ["FAMILIES", "POLYNOMIAL_FAMILIES", "ForwardNet", "build"]
