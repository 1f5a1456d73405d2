"""High-order families in torch: MLP, CNN, DNN and the LSTM over one cycle; each predicts thrust and power at once."""

from __future__ import annotations

import math

import torch
from torch import nn

from analysis.kinematics import BACKWARD_EXTRA_DEG, PITCH_LEAD_AT_ZERO_SPO_DEG
from analysis.models.base import ANGLE_SCALE_DEG, N_INPUTS, N_OUTPUTS, CommandedSeries, ForwardNet


class MLP(ForwardNet):
    """Multi-layer perceptron regression in the scikit-learn sense: one hidden ReLU layer on the static values."""

    def __init__(self, hidden: int = 64) -> None:
        super().__init__()
        self.hidden = hidden
        self.net = nn.Sequential(nn.Linear(N_INPUTS, hidden), nn.ReLU(), nn.Linear(hidden, N_OUTPUTS))

    def architecture(self) -> dict[str, int | float | str]:
        return {"hidden": self.hidden}

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.net(xn)


class DNN(ForwardNet):
    """Dense network: `layers` fully connected SiLU layers of `width` units on the static values."""

    def __init__(self, width: int = 128, layers: int = 3) -> None:
        super().__init__()
        self.width, self.layers = width, layers
        mods: list[nn.Module] = []
        for i in range(layers):
            mods += [nn.Linear(N_INPUTS if i == 0 else width, width), nn.SiLU()]
        self.net = nn.Sequential(*mods, nn.Linear(width, N_OUTPUTS))

    def architecture(self) -> dict[str, int | float | str]:
        return {"width": self.width, "layers": self.layers}

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.net(xn)


class CNN(ForwardNet):
    """Circular 1-D convolutions over the commanded stroke/pitch cycle, pooled, plus the static values."""

    def __init__(self, steps: int = 32, channels: int = 16, hidden: int = 64) -> None:
        super().__init__()
        self.steps, self.channels, self.hidden = steps, channels, hidden
        self.series = CommandedSeries(steps)
        self.conv = nn.Sequential(
            nn.Conv1d(2, channels, 5, padding=2, padding_mode="circular"), nn.ReLU(),
            nn.Conv1d(channels, channels, 5, padding=2, padding_mode="circular"), nn.ReLU(),
        )
        self.head = nn.Sequential(nn.Linear(2 * channels + N_INPUTS, hidden), nn.ReLU(), nn.Linear(hidden, N_OUTPUTS))

    def architecture(self) -> dict[str, int | float | str]:
        return {"steps": self.steps, "channels": self.channels, "hidden": self.hidden}

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        h = self.conv(self.series(raw).transpose(1, 2))  # (B, C, steps)
        pooled = torch.cat((h.mean(dim=2), h.amax(dim=2)), dim=1)
        return self.head(torch.cat((pooled, xn), dim=1))


class LSTM(ForwardNet):
    """Reads the commanded stroke and pitch over one cycle (with phase and the static values at each step) and
    predicts the thrust and power histories; their means over the cycle are the predicted cycle values."""

    def __init__(self, steps: int = 50, hidden: int = 32, layers: int = 2) -> None:
        super().__init__()
        self.steps, self.hidden, self.layers = steps, hidden, layers
        self.series = CommandedSeries(steps)
        phase = (torch.arange(steps, dtype=torch.float32) + 0.5) / steps
        self.register_buffer("phase_feat", torch.stack((torch.sin(2 * math.pi * phase),
                                                        torch.cos(2 * math.pi * phase)), dim=-1))
        self.lstm = nn.LSTM(2 + 2 + N_INPUTS, hidden, num_layers=layers, batch_first=True)
        self.head = nn.Linear(hidden, N_OUTPUTS)

    def architecture(self) -> dict[str, int | float | str]:
        return {"steps": self.steps, "hidden": self.hidden, "layers": self.layers}

    def history_normalised(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        """(B, steps, 2) normalised thrust and power over the cycle."""
        b = raw.shape[0]
        seq = torch.cat((self.series(raw), self.phase_feat.expand(b, -1, -1),
                         xn[:, None, :].expand(-1, self.steps, -1)), dim=-1)
        out, _ = self.lstm(seq)
        return self.head(out)

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        return self.history_normalised(xn, raw).mean(dim=1)

    def history(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, steps, 2) thrust (N) and power (W) histories at the bin centres of one cycle."""
        return self.history_normalised(self.normalise_x(raw), raw) * self.y_std + self.y_mean


def activate_(h: torch.Tensor, act: str | None) -> torch.Tensor:
    """A dense layer's activation ('silu', 'relu' or none) in place; returns h (the fast paths' one rule)."""
    if act == "silu":
        torch.nn.functional.silu(h, inplace=True)
    elif act == "relu":
        torch.relu_(h)
    return h


class DenseFastPath:
    """The forward pass of a dense family (MLP, DNN: Linear layers with ReLU/SiLU between) with the fewest torch
    dispatches: one addmm per layer on pre-transposed weights, in-place activations, no nn.Module calls, and the
    input z-score and the output de-normalisation folded into the first and last layers' weights (computed once in
    float64: W1 / x_std, b1 - (x_mean / x_std) W1; WL y_std, bL y_std + y_mean), so a call does exactly the
    affine layers and activations a bare nn.Sequential does.

    Exported from the module's own tensors (copied once), so the saved weights and the card are unchanged. Outputs
    agree with the module's forward to ~1e-7 relative (tested to 1e-6; folding reassociates the first and last
    layers' sums). Module call overhead dominates at the inverse search's batch sizes (tens of gaits): measured on
    the loaded 2-core machine, 48 gaits of the 3 x 128 DNN take ~205 us through the module and ~97 us here, 1 gait
    113 vs 44 us. (A pure-numpy version was slower: OpenBLAS sgemm and scipy's expit lose to torch's kernels at
    these sizes.) Call it under torch.inference_mode, or with inputs that do not require grad.
    """

    def __init__(self, layers: list[tuple[torch.Tensor, torch.Tensor, str | None]]) -> None:
        self.layers = layers  # (weight (in, out): a transposed view, bias (out,), activation after it or None), folded

    @classmethod
    def from_net(cls, net: nn.Module) -> DenseFastPath | None:
        """The fast path of a net whose `.net` is a Linear/ReLU/SiLU stack; None for any other (those keep the
        module's forward). Which families use it is their registry row's `dense_fast_path` (analysis.models.families):
        the row also vouches that the net's core is `.net` applied to the z-scored inputs."""
        seq = getattr(net, "net", None)
        if not isinstance(seq, nn.Sequential):
            return None
        mods = list(seq)
        layers: list[tuple[torch.Tensor, torch.Tensor, str | None]] = []
        for i, m in enumerate(mods):
            if isinstance(m, nn.Linear):
                nxt = mods[i + 1] if i + 1 < len(mods) else None
                act = {nn.SiLU: "silu", nn.ReLU: "relu"}.get(type(nxt)) if nxt is not None else None
                if nxt is not None and act is None:
                    return None
                layers.append((m.weight.detach().t().contiguous(), m.bias.detach().clone(), act))
            elif not isinstance(m, (nn.SiLU, nn.ReLU)):
                return None
        if not layers:
            return None
        x_mean, x_std, y_mean, y_std = (getattr(net, k).detach().double() for k in ("x_mean", "x_std", "y_mean",
                                                                                      "y_std"))
        if layers[0][0].shape[0] != x_mean.numel() or layers[-1][0].shape[1] != y_std.numel():
            return None  # not a z-scored inputs -> outputs stack (e.g. a net whose Linear outputs a history)
        folded = [(w.double(), b.double(), act) for w, b, act in layers]
        w, b, act = folded[0]
        folded[0] = (w / x_std[:, None], b - (x_mean / x_std) @ w, act)
        w, b, act = folded[-1]
        folded[-1] = (w * y_std[None, :], b * y_std + y_mean, act)
        # each weight as the transposed view of an (out, in) contiguous matrix, the layout nn.Linear hands to the
        # BLAS: for the narrow output layer (128 -> 2) at 4096 rows an (in, out) contiguous weight took 439 us
        # against 92 us this way (torch 2.13, one thread); the square layers are the same either way
        return cls([(w.float().t().contiguous().t(), b.float().contiguous(), act) for w, b, act in folded])

    def __call__(self, raw: torch.Tensor) -> torch.Tensor:
        """(N, 5) float32 raw gait values -> (N, 2) thrust (N) and power (W)."""
        h = raw
        for w, b, act in self.layers:
            h = activate_(torch.addmm(b, h, w), act)
        return h


class LstmFastPath:
    """The LSTM's cycle-mean prediction with the fewest torch dispatches: the input sequence written into one
    preallocated tensor (phase columns copied, not concatenated), the module's own fused nn.LSTM kernel, then the
    cycle mean taken before the linear head (mean(head(h_t)) = head(mean(h_t)): the head runs on B rows, not
    B x steps). Measured on the loaded 2-core machine, 34 gaits: the sequence build 290 -> ~60 us and the head
    172 -> ~40 us of a ~1.5 ms call (docs/performance.md); outputs agree with the module to ~1e-6 (the head's sum
    is reassociated). Exported from the module's own tensors; the weights and the card are unchanged. It enters
    torch.inference_mode itself (the nn.LSTM's parameters require grad)."""

    def __init__(self, net: LSTM) -> None:
        self.lstm, self.steps = net.lstm, net.steps
        self.sin_p = net.series.sin_p.detach().clone()
        self.cos_p = net.series.cos_p.detach().clone()
        self.phase = net.phase_feat.detach().clone()
        self.w_head = net.head.weight.detach().t().contiguous()
        self.b_head = net.head.bias.detach().clone()
        self.x_mean, self.x_std, self.y_mean, self.y_std = (getattr(net, k).detach().clone()
                                                            for k in ("x_mean", "x_std", "y_mean", "y_std"))

    @classmethod
    def from_net(cls, net: nn.Module) -> LstmFastPath | None:
        """The fast path of an `LSTM` (exactly that class: a subclass may change its forward), else None."""
        return cls(net) if type(net) is LSTM else None

    def __call__(self, raw: torch.Tensor) -> torch.Tensor:
        """(N, 5) float32 raw gait values -> (N, 2) cycle-mean thrust (N) and power (W)."""
        with torch.inference_mode():
            return self._forward(raw)

    def _forward(self, raw: torch.Tensor) -> torch.Tensor:
        b = raw.shape[0]
        seq = torch.empty((b, self.steps, 2 + 2 + N_INPUTS))
        delta = torch.deg2rad(raw[:, 3:4] + PITCH_LEAD_AT_ZERO_SPO_DEG + BACKWARD_EXTRA_DEG * raw[:, 4:5])
        torch.mul(raw[:, 1:2] / ANGLE_SCALE_DEG, self.sin_p, out=seq[:, :, 0])
        torch.mul(raw[:, 2:3] / ANGLE_SCALE_DEG, torch.addcmul(self.cos_p * torch.sin(delta), self.sin_p,
                                                               torch.cos(delta)), out=seq[:, :, 1])
        seq[:, :, 2:4] = self.phase
        seq[:, :, 4:] = ((raw - self.x_mean) / self.x_std)[:, None, :]
        out, _ = self.lstm(seq)
        h = torch.addmm(self.b_head, out.mean(dim=1), self.w_head)
        return h.mul_(self.y_std).add_(self.y_mean)
