"""Ensembles as a wrapper around any trained family: N members (seeds seed..seed+N-1) give a mean and a spread.

`Ensemble` is the module saved and loaded (one state_dict, keys `members.<i>.<member key>`, tensors only). Its
members are evaluated together in one batched call (`batched_members`):

- dense families (rows with `dense_fast_path`: mlp, dnn): `StackedDense`, the members' DenseFastPath tensors stacked
  to (M, in, out) weights and (M, 1, out) biases, one `torch.baddbmm` per layer for all members at once;
- other families: a loop over the members' modules. `torch.func.stack_module_state` + `torch.func.vmap` over
  `functional_call` (`use_vmap=True`) batches the CNN, but measured slower than the loop on one thread (2-member
  CNN, thread CPU p50: 1 gait 1.0 ms vs 0.3 ms, 100 gaits 1.9 vs 1.2 ms; tests/benchmarks/bench_uncertainty.py),
  and cannot batch the LSTM at all (no batching rule for aten::lstm: it falls back to the loop).

Each returns (M, N, 2) thrust and power per member; the mean and the spread (population std across members) follow.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import torch
from torch import nn

from analysis.models.base import ForwardNet
from analysis.models.neural import DenseFastPath, activate_

#: how an ensemble's file and name spell it: '<family>-ens<N>' (MODELS/<material>/dnn-ens5.{pt,json})
ENSEMBLE_TAG = "-ens"


def ensemble_name(family: str, members: int | None) -> str:
    """'dnn' for a single model, 'dnn-ens5' for an ensemble of five."""
    return family if not members else f"{family}{ENSEMBLE_TAG}{members}"


def parse_name(name: str) -> tuple[str, int | None]:
    """'dnn-ens5' -> ('dnn', 5); 'dnn' -> ('dnn', None); 'dnn-ens' -> ('dnn', 0): any ensemble of dnn."""
    base, tag, n = name.rpartition(ENSEMBLE_TAG)
    if tag and base and (n == "" or (n.isdigit() and int(n) >= 2)):
        return base, int(n) if n else 0
    return name, None


class Ensemble(nn.Module):
    """M members of one family trained with different seeds on the same split; `forward` is their mean."""

    def __init__(self, members: list[ForwardNet]) -> None:
        super().__init__()
        if len(members) < 2:
            raise ValueError(f"an ensemble needs at least 2 members, got {len(members)}")
        self.members = nn.ModuleList(members)
        self.family = members[0].family

    def __len__(self) -> int:
        return len(self.members)

    def architecture(self) -> dict[str, int | float | str]:
        """The members' constructor arguments (all members share them)."""
        return self.members[0].architecture()  # type: ignore[operator,no-any-return]

    def normalisation(self) -> dict[str, list[float]]:
        """Member 0's normalisation (every member's is the same: the same training gaits)."""
        return self.members[0].normalisation()  # type: ignore[operator,no-any-return]

    def members_forward(self, raw: torch.Tensor) -> torch.Tensor:
        """(M, B, 2) each member's thrust and power (the module path, a loop; prediction uses batched_members)."""
        return torch.stack([m(raw) for m in self.members])

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 2) the members' mean."""
        return self.members_forward(raw).mean(dim=0)

    def history(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, steps, 2) the members' mean history (families that predict histories)."""
        return torch.stack([m.history(raw) for m in self.members]).mean(dim=0)  # type: ignore[operator]


class StackedDense:
    """All members of a dense ensemble in one pass: per layer one baddbmm over stacked (M, in, out) weights.

    Built from each member's DenseFastPath (the same tensors, re-arranged once), so each member's slice of the
    output equals its own fast path to float rounding (tested to 1e-5 against the per-member loop).
    """

    def __init__(self, paths: list[DenseFastPath]) -> None:
        n_layers = {len(p.layers) for p in paths}
        acts = {tuple(a for _, _, a in p.layers) for p in paths}
        if len(n_layers) != 1 or len(acts) != 1:
            raise ValueError("ensemble members differ in architecture")
        self.m = len(paths)
        # (M, in, out) weights as transposed views of (M, out, in) contiguous stacks (DenseFastPath's layout)
        self.layers = [(torch.stack([p.layers[i][0].t() for p in paths]).contiguous().transpose(1, 2),
                        torch.stack([p.layers[i][1] for p in paths])[:, None, :].contiguous(),
                        paths[0].layers[i][2]) for i in range(len(paths[0].layers))]

    def __call__(self, raw: torch.Tensor) -> torch.Tensor:
        """(N, 5) float32 -> (M, N, 2) thrust (N) and power (W) of every member (each member's normalisation is
        folded into its first and last layers: DenseFastPath)."""
        w, b, act = self.layers[0]
        h = activate_(torch.baddbmm(b, raw.expand(self.m, -1, -1), w), act)  # (M, N, width)
        for w, b, act in self.layers[1:]:
            h = activate_(torch.baddbmm(b, h, w), act)
        return h


def _vmapped(members: nn.ModuleList) -> Callable[[torch.Tensor], torch.Tensor] | None:
    """torch.func over stacked member states, or None when vmap cannot batch the module (tried once on 2 gaits)."""
    import copy

    from torch.func import functional_call, stack_module_state, vmap

    params, buffers = stack_module_state(list(members))
    base = copy.deepcopy(members[0]).to("meta")

    def one(p: dict[str, Any], b: dict[str, Any], x: torch.Tensor) -> torch.Tensor:
        return functional_call(base, (p, b), (x,))

    fn = vmap(one, in_dims=(0, 0, None))

    def call(raw: torch.Tensor) -> torch.Tensor:
        return fn(params, buffers, raw)  # type: ignore[no-any-return]

    try:
        with torch.inference_mode():
            probe = torch.zeros(2, 5)
            probe[:, 0] = 1.0
            got = call(probe)
            want = torch.stack([m(probe) for m in members])
        if got.shape != want.shape or not torch.allclose(got, want, atol=1e-5, rtol=1e-5):
            return None
    except Exception:  # no batching rule for an op of the module (aten::lstm): the loop runs instead
        return None
    return call


def batched_members(ens: Ensemble, dense: bool,
                    use_vmap: bool = False) -> tuple[Callable[[torch.Tensor], torch.Tensor], str]:
    """(fn, how): fn maps (N, 5) float32 raw gaits -> (M, N, 2); how is 'baddbmm', 'vmap' or 'loop'.
    `dense` is the family row's dense_fast_path; `use_vmap` tries torch.func.vmap for the others (slower than the
    loop where measured, module docstring). Call under torch.inference_mode (the fast path needs none)."""
    if dense:
        paths = [DenseFastPath.from_net(m) for m in ens.members]
        if all(p is not None for p in paths):
            return StackedDense(paths), "baddbmm"  # type: ignore[arg-type]
    fn = _vmapped(ens.members) if use_vmap else None
    if fn is not None:
        return fn, "vmap"
    return ens.members_forward, "loop"
