"""Trains one family for one material: seeded, single-threaded by default, early stopping, progress with ETA."""

from __future__ import annotations

import contextlib
import copy
import dataclasses
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from analysis.models.base import ForwardNet
from analysis.models.calibration import MIN_SCORES, fit_calibration, no_intervals
from analysis.models.data import CAL_FRACTIONS, FOLD_MIN_LEVELS, MaterialData, Split
from analysis.models.ensemble import Ensemble
from analysis.models.families import Family, get_family
from analysis.models.validity import build_validity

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
    #: how the prediction intervals are calibrated (docs/models.md, analysis.models.data.CAL_SCHEMES): 'holdout'
    #: (cal_fraction of the paper's holdout gaits, whole twin groups, never trained on; the rest of the holdout
    #: evaluates them; without enough holdout gaits it falls back to 'planes', `resolve_calibration`), 'planes'
    #: (leave-one-plane-out folds of the training gaits, one more fit per fold; the model trains on all of them),
    #: 'random' (a calibration split of cal_fraction of the non-holdout gaits, not trained on); 'none': no intervals
    cal_scheme: str = "holdout"
    cal_fraction: float | None = None  # None: the scheme's default (analysis.models.data.CAL_FRACTIONS)
    architecture: dict[str, Any] = field(default_factory=dict)

    def resolved(self, family: str) -> TrainSettings:
        """A copy with the family's defaults (its registry row) filled in; an unknown family is an error."""
        row = get_family(family)
        s = copy.deepcopy(self)
        s.max_epochs = int(row.max_epochs) if s.max_epochs is None else s.max_epochs
        s.lr = float(row.lr) if s.lr is None else s.lr
        if s.cal_scheme not in CAL_FRACTIONS:
            raise ValueError(f"unknown calibration scheme {s.cal_scheme!r}; known: {', '.join(CAL_FRACTIONS)}")
        s.cal_fraction = CAL_FRACTIONS[s.cal_scheme] if s.cal_fraction is None else float(s.cal_fraction)
        for name, value, least in (("max_epochs", s.max_epochs, 0 if row.closed_form else 1),
                                   ("patience", s.patience, 0), ("threads", s.threads, 1)):
            if value < least:
                raise ValueError(f"{name} {value}: must be at least {least}")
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


def mae(model: ForwardNet | Ensemble, x: np.ndarray, y: np.ndarray) -> dict[str, float]:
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


#: the 'holdout' scheme needs at least this many calibration gaits (and as many left to evaluate on); below, it
#: falls back to 'planes'. 20 scores make the 90 % quantile the 19th of 20 (finite; 9 is the least), and a campaign
#: with fewer holdout gaits has no holdout worth the name
HOLDOUT_CAL_MIN = 20


class TrainingDataError(ValueError):
    """A material whose gaits cannot give a model worth saving (too few for the split); the message says the fix."""


def check_trainable(data: MaterialData, split: Split, settings: TrainSettings | None = None) -> None:
    """TrainingDataError unless `split` holds at least one training gait, and one validation and one test gait where
    the settings ask for those parts (early stopping needs the validation gaits, the reported error the test gaits:
    without them the card's metrics are NaN; a fraction of 0 asks for none). With the default fractions (15 % test,
    15 % validation) that takes 4 gaits outside the paper's holdout."""
    s = settings or TrainSettings()
    c = split.counts()
    parts = ["train"] + (["val"] if s.val_fraction > 0 else []) + (["test"] if s.test_fraction > 0 else [])
    if min(c[p] for p in parts) >= 1:
        return
    pool = len(data.gaits) - c["holdout"]
    also = f", or pass --no-holdout to train on the {c['holdout']} holdout gait(s) too" if c["holdout"] else ""
    raise TrainingDataError(
        f"{data.material}: {len(data.gaits)} usable gaits, {pool} outside the paper's holdout, give {c['train']} "
        f"training, {c['val']} validation and {c['test']} test gaits; training needs at least one of each (at least 4 "
        f"gaits outside the holdout with the default split); record more gaits{also}")


def _split(data: MaterialData, s: TrainSettings) -> Split:
    return data.split(s.holdout, s.test_fraction, s.val_fraction, s.split_seed, s.cal_fraction, s.cal_scheme)


def resolve_calibration(data: MaterialData, settings: TrainSettings) -> tuple[TrainSettings, Split, str]:
    """The settings with the calibration scheme that applies to `data`, its split, and why it changed ('' if not).

    'holdout' needs the paper's holdout kept out of training and at least HOLDOUT_CAL_MIN gaits on each side
    (calibration, evaluation); otherwise 'planes' (leave-one-plane-out folds of the training gaits) replaces it, and
    the card records 'planes' (evaluate and report recompute the split from it). `settings` must be resolved."""
    s = copy.deepcopy(settings)
    split = _split(data, s)
    if s.cal_scheme != "holdout":
        return s, split, ""
    n_cal, n_eval = int(split.cal.sum()), int(split.evaluation.sum())
    if min(n_cal, n_eval) >= HOLDOUT_CAL_MIN:
        return s, split, ""
    why = ("the paper's holdout is in training (--no-holdout)" if not s.holdout else
           f"the holdout gives {n_cal} calibration and {n_eval} evaluation gaits (fewer than {HOLDOUT_CAL_MIN})")
    s.cal_scheme, s.cal_fraction = "planes", CAL_FRACTIONS["planes"]
    return s, _split(data, s), f"holdout calibration not possible ({why}): leave-one-plane-out folds instead"


def calibration_count(data: MaterialData, s: TrainSettings, split: Split) -> tuple[int, str]:
    """(calibration gaits, what they are) for s.cal_scheme on `split` ('none': 0)."""
    if s.cal_scheme == "planes":
        folds = data.plane_folds(split, s.split_seed)
        if not folds:
            return 0, (f"no input has {FOLD_MIN_LEVELS} trained levels for a leave-one-plane-out fold, so there are "
                       "no calibration gaits")
        n = sum(int(k.sum()) for _, k in folds)
        many = len(folds) > 1
        return n, f"the {len(folds)} leave-one-plane-out fold{'s hold' if many else ' holds'} {n} calibration gaits"
    n = int(split.cal.sum())
    return n, f"the {s.cal_scheme} calibration split holds {n} gaits"


def random_fraction(data: MaterialData, s: TrainSettings) -> float | None:
    """The smallest --calibration-fraction (0.01 steps, at most 0.5) whose random calibration split holds at least
    MIN_SCORES gaits and leaves a gait to train on; None when none does."""
    for f in np.round(np.arange(0.01, 0.505, 0.01), 2):
        sp = data.split(s.holdout, s.test_fraction, s.val_fraction, s.split_seed, float(f), "random")
        if sp.cal.sum() >= MIN_SCORES and sp.train.sum() >= 1:
            return float(f)
    return None


def calibration_shortfall(data: MaterialData, s: TrainSettings, split: Split) -> tuple[int, str, str]:
    """(calibration gaits, why, fix): why is '' when s.cal_scheme gives a finite 90 % interval on `split` (at least
    MIN_SCORES calibration gaits) or is 'none'; else it names the count and the minimum, and fix what would help."""
    if s.cal_scheme == "none":
        return 0, "", ""
    n, what = calibration_count(data, s, split)
    if n >= MIN_SCORES:
        return n, "", ""
    why = f"{what}; a 90 % interval needs at least {MIN_SCORES}"
    f = random_fraction(data, s)
    if f is not None and (s.cal_scheme != "random" or f > (s.cal_fraction or 0.0)):
        fix = (f"record more gaits, or train with --calibration random --calibration-fraction {f:g} (keeps "
               f"{MIN_SCORES} calibration gaits out of training)")
    else:
        fix = "record more gaits (docs/campaign.md)"
    return n, why, fix


def _fit_one(data: MaterialData, row: Family, s: TrainSettings, split: Split, dev: torch.device,
             progress: bool) -> tuple[ForwardNet, dict[str, Any], torch.device]:
    """One model of `row` fitted on split.train (seeded by s.seed); on CPU, eval mode."""
    torch.manual_seed(s.seed)
    model = row.build(**s.architecture)
    x, y = data.x, data.y
    model.set_normalisation(x[split.train], y[split.train])
    if row.closed_form:
        info: dict[str, Any] = model.fit(x[split.train], y[split.train], x[split.val], y[split.val])  # type: ignore[operator]
        dev = torch.device("cpu")
    else:
        info = _fit_network(model, row, data, split, s, dev, progress)
    return model.to("cpu").eval(), info, dev


def _fit(data: MaterialData, row: Family, s: TrainSettings, split: Split, members: int,
         progress: bool) -> tuple[ForwardNet | Ensemble, list[dict[str, Any]], torch.device]:
    """A single model (`members` 0) or an Ensemble of `members` with seeds s.seed.., fitted on split.train."""
    dev = pick_device(s.device)
    if not members:
        model, info, dev = _fit_one(data, row, s, split, dev, progress)
        return model, [info], dev
    nets, fits = [], []
    for i in range(members):
        si = copy.deepcopy(s)
        si.seed = s.seed + i
        net, info, dev = _fit_one(data, row, si, split, pick_device(s.device), progress)
        nets.append(net)
        fits.append({"seed": si.seed, **info})
    return Ensemble(nets).eval(), fits, dev


def _mean_spread(model: ForwardNet | Ensemble, x: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Predictions (n, 2) and, for an ensemble, the spread (population std across members)."""
    xt = torch.as_tensor(x, dtype=torch.float32)
    with torch.inference_mode():
        if isinstance(model, Ensemble):
            per = model.members_forward(xt).double()
            return per.mean(dim=0).numpy(), per.std(dim=0, correction=0).numpy()
        return model(xt).double().numpy(), None


def _calibrate(model: ForwardNet | Ensemble, data: MaterialData, row: Family, s: TrainSettings, split: Split,
               members: int, progress: bool) -> dict[str, Any] | None:
    """The calibration section (analysis.models.calibration) by s.cal_scheme; None for 'none'; method 'none' with
    the reason when the scheme gives fewer than MIN_SCORES calibration gaits (`calibration_shortfall`).

    'holdout': the trained model scored on the holdout's calibration gaits (their ids go into the card, so evaluate
    reports coverage on the other holdout gaits only). 'random': the trained model scored on the calibration split.
    'planes': for each leave-one-plane-out fold (MaterialData.plane_folds) the same kind of model (same seeds, same
    settings) fitted without the fold's gaits scores them; the scores of every fold are pooled (cross-conformal)."""
    x, y = data.x, data.y
    base = {"split": s.cal_scheme, "split_seed": s.split_seed}
    if s.cal_scheme == "none":
        return None
    n, why, fix = calibration_shortfall(data, s, split)
    if why:  # an interval from fewer scores would be infinite: none, and the card says why
        return no_intervals(why, fix, n, base)
    if s.cal_scheme == "holdout":
        if not split.cal.any():
            return None
        mu, spread = _mean_spread(model, x[split.cal])
        return fit_calibration(y[split.cal], mu, spread, {
            **base, "fraction": s.cal_fraction, "evaluation_gaits": int(split.evaluation.sum()),
            "gait_ids": [str(v) for v in data.gaits.gait_id.to_numpy()[split.cal]],
            "note": "split conformal on a seeded part of the paper's holdout (whole twin groups), not trained on; "
                    "the rest of the holdout (evaluation_gaits) is what coverage is reported on"})
    if s.cal_scheme == "random":
        if not split.cal.any():
            return None
        mu, spread = _mean_spread(model, x[split.cal])
        return fit_calibration(y[split.cal], mu, spread, {
            **base, "fraction": s.cal_fraction,
            "note": "split conformal: the calibration split's gaits, not trained on, not used for early stopping"})
    if s.cal_scheme != "planes":
        return None
    folds = data.plane_folds(split, s.split_seed)
    if not folds:
        return None
    ys, mus, spreads, described = [], [], [], []
    for (col, level), mask in folds:
        fold_model, _, _ = _fit(data, row, s, dataclasses.replace(split, train=split.train & ~mask), members,
                                progress)
        mu, spread = _mean_spread(fold_model, x[mask])
        ys.append(y[mask])
        mus.append(mu)
        spreads.append(spread)
        described.append({"input": col, "level": level, "gaits": int(mask.sum())})
    spread_all = None if spreads[0] is None else np.concatenate(spreads)
    return fit_calibration(np.concatenate(ys), np.concatenate(mus), spread_all, {
        **base, "folds": described,
        "note": "cross-conformal over leave-one-plane-out folds: each fold's gaits scored by a model of the same "
                "settings fitted without them (the final model trains on every training gait)"})


def _with_fallback(calibration: dict[str, Any] | None, fallback: str) -> dict[str, Any] | None:
    """The calibration section with `requested: holdout` and the reason when the holdout scheme fell back."""
    if calibration is not None and fallback:
        calibration = {**calibration, "requested": "holdout", "fallback": fallback}
    return calibration


def _finish(model: ForwardNet | Ensemble, data: MaterialData, s: TrainSettings, split: Split, dev: torch.device,
            info: dict[str, Any], calibration: dict[str, Any] | None) -> dict[str, Any]:
    """The training report: settings, split counts, device, fit, metrics, validity domain and calibration."""
    x, y = data.x, data.y
    parts = ("train", "val", "test", "holdout", "cal") if split.cal.any() else ("train", "val", "test", "holdout")
    if (split.cal & split.holdout).any():
        parts += ("evaluation",)  # the holdout less its calibration gaits
    metrics = {k: mae(model, x[getattr(split, k)], y[getattr(split, k)]) for k in parts}
    return {"settings": s.as_dict(), "split": split.counts(), "device": str(dev), "fit": info, "metrics": metrics,
            "validity": build_validity(x[split.train]), "calibration": calibration}


def train(data: MaterialData, family: str, settings: TrainSettings | None = None,
          progress: bool = True) -> tuple[ForwardNet, dict[str, Any]]:
    """Train `family` on `data`'s training split; returns the model (on CPU, eval mode) and a training report.

    The report holds the resolved settings, the split counts, the device, the metrics on every split, the validity
    domain (analysis.models.validity) and the calibration of its prediction intervals (absolute residuals,
    `_calibrate`, by the scheme `resolve_calibration` settles; None with cal_scheme 'none').
    """
    row = get_family(family)
    s, split, fallback = resolve_calibration(data, (settings or TrainSettings()).resolved(family))
    check_trainable(data, split, s)
    with torch_threads(s.threads):
        model, infos, dev = _fit(data, row, s, split, 0, progress)
        calibration = _with_fallback(_calibrate(model, data, row, s, split, 0, progress), fallback)
        report = _finish(model, data, s, split, dev, infos[0], calibration)
    return model, report  # type: ignore[return-value]


def train_ensemble(data: MaterialData, family: str, members: int = 5, settings: TrainSettings | None = None,
                   progress: bool = True) -> tuple[Ensemble, dict[str, Any]]:
    """`members` models of `family` with seeds seed..seed+members-1 on the same split; returns the Ensemble and a
    report as `train`'s (metrics of the members' mean, calibration on normalised residuals |y - mean| / spread),
    plus `ensemble` (members, seeds) and each member's fit under fit['members']."""
    row = get_family(family)
    if members < 2:
        raise ValueError(f"an ensemble needs at least 2 members, got {members}")
    if row.closed_form:
        raise ValueError(f"{family} is fitted in closed form: its members would be identical; ensembles take a "
                         f"trained (neural) family")
    s, split, fallback = resolve_calibration(data, (settings or TrainSettings()).resolved(family))
    check_trainable(data, split, s)
    with torch_threads(s.threads):
        ens, fits, dev = _fit(data, row, s, split, members, progress)
        calibration = _with_fallback(_calibrate(ens, data, row, s, split, members, progress), fallback)
        report = _finish(ens, data, s, split, dev, {"members": fits}, calibration)
    report["ensemble"] = {"members": members, "seeds": [f["seed"] for f in fits],
                          "spread": "population standard deviation across the members (ddof 0)"}
    return ens, report  # type: ignore[return-value]
