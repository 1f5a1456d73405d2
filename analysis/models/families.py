"""The model families as rows of one registry: every fact that tells one family from another is written here once.

A row gives the family's name, its constructor, its training defaults (closed form, or max epochs and learning
rate for gradient training) and what it offers the code around it: whether it predicts histories (time series over
one cycle: trained on them too, `ForwardModel.predict_history` works), whether its cost grows with the batch (the
inverse search de-duplicates big batches and Hooke-Jeeves takes its sequential form, `SearchConfig.hj_exploration =
'auto'`) and whether the dense fast path applies (`analysis.models.neural.DenseFastPath`). Training, artifacts,
prediction, the CLI and the inverse adapter read the row; none of them names a family.

A name without a row is an error that names the known families (`UnknownFamilyError`), never a default. Torch-free:
the built-in constructors import their classes when called, so the CLI lists the families without loading torch.
Adding a family: docs/models.md, "Adding a model family".
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from analysis.models.base import ForwardNet


class UnknownFamilyError(ValueError):
    """A family name the registry has no row for; the message names the known families."""


@dataclass(frozen=True)
class Family:
    """One row of the registry (see the module docstring)."""

    name: str
    #: architecture keyword arguments (the card's `architecture`) -> a fresh, untrained ForwardNet
    make: Callable[..., ForwardNet]
    #: fitted in one step by the net's own `fit(x, y, x_val, y_val)` (ridge), no epochs; else Adam (training.py)
    closed_form: bool = False
    #: gradient training defaults (TrainSettings None = these); closed-form rows keep 0 (recorded in the card)
    max_epochs: int = 0
    lr: float = 0.0
    #: predicts the thrust and power histories: the net has `steps`, `history_normalised(xn, raw)` and
    #: `history(raw)`; trained on the mean histories as well as the cycle means
    histories: bool = False
    #: per-gait cost dominates a call (recurrence, convolutions): de-duplicate big batches, sequential Hooke-Jeeves
    batch_cost: bool = False
    #: a plain Linear/activation stack in `.net` on the z-scored inputs: predict through DenseFastPath
    dense_fast_path: bool = False

    def __post_init__(self) -> None:
        if self.closed_form and (self.max_epochs or self.lr):
            raise ValueError(f"family {self.name!r}: a closed-form family takes no max_epochs or lr")
        if not self.closed_form and (self.max_epochs < 1 or not self.lr > 0):
            raise ValueError(f"family {self.name!r}: a trained family needs max_epochs >= 1 and lr > 0, "
                             f"got {self.max_epochs} and {self.lr}")

    def build(self, **architecture: Any) -> ForwardNet:
        """A fresh (untrained) model of this family; `architecture` overrides the constructor's defaults."""
        net = self.make(**architecture)
        net.family = self.name  # the card's family and the file name come from the row
        return net


def lazy(target: str, **fixed: Any) -> Callable[..., ForwardNet]:
    """A constructor 'module:Class' imported at the first call; `fixed` arguments win over the architecture."""
    module, attr = target.split(":")

    def make(**architecture: Any) -> ForwardNet:
        cls = getattr(importlib.import_module(module), attr)
        return cls(**{**architecture, **fixed})  # type: ignore[no-any-return]

    make.__qualname__ = make.__name__ = f"make_{attr}"
    return make


#: name -> row, in the order of the paper's table (reduced-order first): listings, `--family all`, the CLI help
REGISTRY: dict[str, Family] = {row.name: row for row in (
    Family("linear", lazy("analysis.models.polynomial:Polynomial", degree=1), closed_form=True),
    Family("quartic", lazy("analysis.models.polynomial:Polynomial", degree=4), closed_form=True),
    Family("mlp", lazy("analysis.models.neural:MLP"), max_epochs=1500, lr=3e-3, dense_fast_path=True),
    Family("cnn", lazy("analysis.models.neural:CNN"), max_epochs=800, lr=2e-3, batch_cost=True),
    Family("dnn", lazy("analysis.models.neural:DNN"), max_epochs=1500, lr=2e-3, dense_fast_path=True),
    Family("lstm", lazy("analysis.models.neural:LSTM"), max_epochs=400, lr=4e-3, histories=True, batch_cost=True),
)}


def family_names() -> tuple[str, ...]:
    """Every registered family, in registry order."""
    return tuple(REGISTRY)


def get_family(name: str) -> Family:
    """The row of `name`; UnknownFamilyError naming the known families if there is none."""
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownFamilyError(f"unknown model family {name!r}; known families: "
                                 f"{', '.join(family_names())}") from None


def build(family: str, **architecture: Any) -> ForwardNet:
    """A fresh (untrained) model of `family`; `architecture` overrides the defaults (see each class)."""
    return get_family(family).build(**architecture)


def register(row: Family) -> Family:
    """Add a row (at the end of the order); a name already registered is refused."""
    if row.name in REGISTRY:
        raise ValueError(f"model family {row.name!r} is already registered")
    REGISTRY[row.name] = row
    return row
