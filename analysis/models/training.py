"""Trains one family for one material: seeded, single-threaded by default, early stopping, progress with ETA."""

from __future__ import annotations

import contextlib
import copy
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from analysis.models.base import ForwardNet
from analysis.models.data import MaterialData, Split
from analysis.models.families import Family, get_family

# the per-family defaults (max epochs, learning rate) are the registry rows' (analysis.models.families); early
# stopping usually ends training well before max_epochs


@dataclass
class TrainSettings:
    """Everything that decides a training run (recorded in the model card). None = the family's default."""

    seed: int = 0
    max_epochs: int | None = None
    patience: int = 150
    lr: float | None = None
    batch_size: int = 32
    weight_decay: float = 0.0
    history_weight: float = 1.0  # LSTM: weight of the history loss beside the cycle-mean loss
    threads: int = 1
    device: str = "auto"  # auto (CUDA if present) | cpu | cuda
    holdout: bool = True  # exclude the paper's holdout from training (evaluate reports it separately)
    test_fraction: float = 0.15
    val_fraction: float = 0.15
    split_seed: int = 0
    architecture: dict[str, Any] = field(default_factory=dict)

    def resolved(self, family: str) -> TrainSettings:
        """A copy with the family's defaults (its registry row) filled in; an unknown family is an error."""
        row = get_family(family)
        s = copy.deepcopy(self)
        s.max_epochs = int(row.max_epochs) if s.max_epochs is None else s.max_epochs
        s.lr = float(row.lr) if s.lr is None else s.lr
        return s

    def as_dict(self) -> dict[str, Any]:
        """Plain data for the card."""
        return asdict(self)


@contextlib.contextmanager
def torch_threads(n: int) -> Iterator[None]:
    """Run with `n` intra-op threads, restoring the previous count afterwards."""
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def pick_device(name: str) -> torch.device:
    """auto -> CUDA when available, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def resample_histories(h: np.ndarray, steps: int) -> np.ndarray:
    """(N, bins, 2) at bin centres -> (N, steps, 2) at the model's bin centres (periodic linear interpolation)."""
    bins = h.shape[1]
    if bins == steps:
        return h
    src = (np.arange(bins) + 0.5) / bins
    dst = (np.arange(steps) + 0.5) / steps
    xp = np.concatenate(([src[-1] - 1.0], src, [src[0] + 1.0]))
    out = np.empty((h.shape[0], steps, h.shape[2]))
    for k in range(h.shape[2]):
        for i in range(h.shape[0]):
            fp = np.concatenate(([h[i, -1, k]], h[i, :, k], [h[i, 0, k]]))
            out[i, :, k] = np.interp(dst, xp, fp)
    return out


def mae(model: ForwardNet, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Mean absolute error in physical units (thrust N, power W) of `model` on (x, y)."""
    if len(x) == 0:
        return {"thrust_mae_n": float("nan"), "power_mae_w": float("nan"), "n": 0}
    dev = next(model.buffers()).device
    with torch.inference_mode():
        pred = model(torch.as_tensor(x, dtype=torch.float32, device=dev)).cpu().double().numpy()
    err = np.abs(pred - y).mean(axis=0)
    return {"thrust_mae_n": float(err[0]), "power_mae_w": float(err[1]), "n": int(len(x))}


def _fit_network(model: ForwardNet, row: Family, data: MaterialData, split: Split, s: TrainSettings,
                 dev: torch.device, progress: bool) -> dict[str, Any]:
    """Adam on normalised MSE with early stopping on the validation cycle means; restores the best weights.

    A family that predicts histories (its row's `histories`) is also fitted to the mean histories.
    """
    x_all, y_all = data.x, data.y
    yn = (y_all - model.y_mean.numpy()) / model.y_std.numpy()
    tx = torch.as_tensor(x_all, dtype=torch.float32, device=dev)
    ty = torch.as_tensor(yn, dtype=torch.float32, device=dev)
    th = None
    if row.histories:
        h = resample_histories(data.histories, model.steps)
        th = torch.as_tensor((h - model.y_mean.numpy()) / model.y_std.numpy(), dtype=torch.float32, device=dev)
    train_idx = torch.as_tensor(np.flatnonzero(split.train), device=dev)
    val_idx = torch.as_tensor(np.flatnonzero(split.val), device=dev)
    model.to(dev)
    opt = torch.optim.Adam(model.parameters(), lr=s.lr, weight_decay=s.weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(s.max_epochs, 1), eta_min=s.lr * 0.02)
    gen = torch.Generator().manual_seed(s.seed)
    best = (float("inf"), 0, copy.deepcopy(model.state_dict()))
    bar = tqdm(range(s.max_epochs), desc=f"{data.material}/{model.family}", disable=not progress, leave=False)
    epoch = -1
    for epoch in bar:
        model.train()
        order = train_idx[torch.randperm(len(train_idx), generator=gen).to(dev)]
        for b in range(0, len(order), s.batch_size):
            idx = order[b:b + s.batch_size]
            if th is not None:
                xn = model.normalise_x(tx[idx])
                hist = model.history_normalised(xn, tx[idx])
                loss = torch.mean((hist.mean(dim=1) - ty[idx]) ** 2)
                loss = loss + s.history_weight * torch.mean((hist - th[idx]) ** 2)
            else:
                loss = torch.mean((model.forward_normalised(tx[idx]) - ty[idx]) ** 2)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
        sched.step()
        model.eval()
        with torch.inference_mode():
            ref = val_idx if len(val_idx) else train_idx
            val = float(torch.mean((model.forward_normalised(tx[ref]) - ty[ref]) ** 2))
        if val < best[0]:
            best = (val, epoch, copy.deepcopy(model.state_dict()))
        bar.set_postfix(val_mse=f"{val:.4g}", best=f"{best[0]:.4g}@{best[1]}")
        if epoch - best[1] >= s.patience:
            break
    bar.close()
    model.load_state_dict(best[2])
    return {"epochs_run": epoch + 1, "best_epoch": best[1], "best_val_mse_normalised": best[0]}


def train(data: MaterialData, family: str, settings: TrainSettings | None = None,
          progress: bool = True) -> tuple[ForwardNet, dict[str, Any]]:
    """Train `family` on `data`'s training split; returns the model (on CPU, eval mode) and a training report.

    The report holds the resolved settings, the split counts, the device and the metrics on every split.
    """
    row = get_family(family)
    s = (settings or TrainSettings()).resolved(family)
    split = data.split(s.holdout, s.test_fraction, s.val_fraction, s.split_seed)
    dev = pick_device(s.device)
    with torch_threads(s.threads):
        torch.manual_seed(s.seed)
        model = row.build(**s.architecture)
        x, y = data.x, data.y
        model.set_normalisation(x[split.train], y[split.train])
        if row.closed_form:
            info: dict[str, Any] = model.fit(x[split.train], y[split.train], x[split.val], y[split.val])  # type: ignore[operator]
            dev = torch.device("cpu")
        else:
            info = _fit_network(model, row, data, split, s, dev, progress)
        model.to("cpu").eval()
        metrics = {k: mae(model, x[getattr(split, k)], y[getattr(split, k)])
                   for k in ("train", "val", "test", "holdout")}
    report = {"settings": s.as_dict(), "split": split.counts(), "device": str(dev), "fit": info, "metrics": metrics}
    return model, report
