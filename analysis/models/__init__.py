"""Forward models gait -> (thrust, power): the paper's six families, training, artifacts, prediction, evaluation."""

from __future__ import annotations

from typing import Any

from analysis.models.families import (
    REGISTRY,
    Family,
    UnknownFamilyError,
    build,
    family_names,
    get_family,
    register,
)

#: the built-in rows' names, in the order of the paper's table (reduced-order first); code that must also see rows
#: registered later calls family_names()
FAMILIES = family_names()


def __getattr__(name: str) -> Any:
    """ForwardNet on first use: importing this package (the registry, the CLI's family list) never loads torch."""
    if name == "ForwardNet":
        from analysis.models.base import ForwardNet

        return ForwardNet
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["FAMILIES", "REGISTRY", "Family", "ForwardNet", "UnknownFamilyError", "build", "family_names",
           "get_family", "register"]
