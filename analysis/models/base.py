"""The common shape of every forward model: raw gait values in, (thrust_n, power_w) out, normalisation inside."""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from analysis.kinematics import BACKWARD_EXTRA_DEG, PITCH_LEAD_AT_ZERO_SPO_DEG

N_INPUTS = 5  # GAIT_COLUMNS: frequency, stroke and pitch amplitudes, stroke-pitch offset, direction
TARGETS = ("thrust_n", "power_w")  # the outputs, in this order (dataset columns, card, predictions)
N_OUTPUTS = len(TARGETS)
ANGLE_SCALE_DEG = 55.0  # commanded angle time series are divided by this (the table's largest amplitude)


class ForwardNet(nn.Module):
    """Base of all families. Buffers hold the input/target normalisation, so weights and scaling travel together.

    Subclasses implement `core(xn, raw)`: normalised inputs (B, 5) and raw inputs -> normalised targets (B, 2).
    """

    family = "base"  # set to the registry row's name by analysis.models.families.build

    def __init__(self) -> None:
        super().__init__()
        self.register_buffer("x_mean", torch.zeros(N_INPUTS))
        self.register_buffer("x_std", torch.ones(N_INPUTS))
        self.register_buffer("y_mean", torch.zeros(N_OUTPUTS))
        self.register_buffer("y_std", torch.ones(N_OUTPUTS))

    def set_normalisation(self, x: np.ndarray, y: np.ndarray) -> None:
        """z-score inputs and targets from the training gaits (a constant input keeps std 1)."""
        xs = x.std(axis=0)
        self.x_mean.copy_(torch.as_tensor(x.mean(axis=0), dtype=torch.float32))
        self.x_std.copy_(torch.as_tensor(np.where(xs > 1e-9, xs, 1.0), dtype=torch.float32))
        self.y_mean.copy_(torch.as_tensor(y.mean(axis=0), dtype=torch.float32))
        self.y_std.copy_(torch.as_tensor(np.maximum(y.std(axis=0), 1e-9), dtype=torch.float32))

    def normalisation(self) -> dict[str, list[float]]:
        """The normalisation as plain lists (for the model card)."""
        return {k: [float(v) for v in getattr(self, k)] for k in ("x_mean", "x_std", "y_mean", "y_std")}

    def normalise_x(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 5) raw gait values -> z-scored."""
        return (raw - self.x_mean) / self.x_std

    def core(self, xn: torch.Tensor, raw: torch.Tensor) -> torch.Tensor:
        """Normalised prediction (B, 2); implemented by each family."""
        raise NotImplementedError

    def forward_normalised(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 2) normalised prediction from raw gait values (the training loss works here)."""
        return self.core(self.normalise_x(raw), raw)

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 5) raw gait values -> (B, 2) thrust (N) and power (W)."""
        return self.forward_normalised(raw) * self.y_std + self.y_mean

    def architecture(self) -> dict[str, int | float | str]:
        """Constructor arguments (for the card and for rebuilding on load)."""
        return {}


class CommandedSeries(nn.Module):
    """The commanded stroke and pitch angles over one cycle, at bin centres, from raw gait values (torch, batched).

    stroke = Phi sin(2 pi p), pitch = Theta sin(2 pi p + delta), delta = 90 deg + SPO (+ 180 deg backward): the
    convention of analysis.kinematics and fin_gait.c. Returns (B, steps, 2), divided by ANGLE_SCALE_DEG.
    """

    def __init__(self, steps: int) -> None:
        super().__init__()
        phase = (torch.arange(steps, dtype=torch.float32) + 0.5) / steps
        self.register_buffer("sin_p", torch.sin(2 * math.pi * phase))
        self.register_buffer("cos_p", torch.cos(2 * math.pi * phase))

    def forward(self, raw: torch.Tensor) -> torch.Tensor:
        """(B, 5) -> (B, steps, 2)."""
        stroke = raw[:, 1:2] / ANGLE_SCALE_DEG
        pitch = raw[:, 2:3] / ANGLE_SCALE_DEG
        delta = torch.deg2rad(raw[:, 3:4] + PITCH_LEAD_AT_ZERO_SPO_DEG + BACKWARD_EXTRA_DEG * raw[:, 4:5])
        s = stroke * self.sin_p
        p = pitch * (self.sin_p * torch.cos(delta) + self.cos_p * torch.sin(delta))
        return torch.stack((s, p), dim=-1)
