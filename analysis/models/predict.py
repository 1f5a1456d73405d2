"""The small API the inverse search uses: load a checked model once, then predict batches of gaits, numpy in and out.

`predict` (mean thrust and power), `predict_sigma` (mean and a calibrated sigma, one batched call), `interval`
(conformal bounds at any level) and `validity` (the trained domain) work for every family, single models and
ensembles alike (docs/models.md, "The API the inverse search uses").
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from analysis.models.artifacts import load_model, model_name, model_paths, resolve_name
from analysis.models.base import ForwardNet
from analysis.models.calibration import LEVEL, Z90, Calibration, UncalibratedError, absence
from analysis.models.ensemble import Ensemble, batched_members
from analysis.models.families import Family, family_names, get_family
from analysis.models.neural import DenseFastPath, LstmFastPath
from analysis.models.validity import Validity
from domain.gait import GAIT_COLUMNS

#: rows per forward pass for very large batches (bounds the LSTM's activation memory); an ensemble's member count
#: divides it
CHUNK = 32768


class ModelCardWarning(UserWarning):
    """A loaded model whose card lacks something (a format-1 card: no validity domain, no intervals)."""


def gaits_array(gaits: pd.DataFrame) -> np.ndarray:
    """(N, 5) float32 array of a table with the GAIT_COLUMNS (direction 0 forward / 1 backward)."""
    return np.ascontiguousarray(gaits[list(GAIT_COLUMNS)].to_numpy(np.float32))


class ForwardModel:
    """A loaded forward model: `predict` maps gaits (N, 5) -> (N, 2) = (thrust_n, power_w).

    Columns of the input: frequency_hz, stroke_amplitude_deg, pitch_amplitude_deg, stroke_pitch_offset_deg,
    direction (commanded values). Only the forward pass runs per call: no card check, no copy when the input is
    already contiguous float32. An ensemble (`members` > 1) predicts the members' mean, evaluated in one batched
    call (`batched`: 'baddbmm', 'vmap' or 'loop'; analysis.models.ensemble).
    """

    def __init__(self, net: ForwardNet | Ensemble, card: dict[str, Any], fast: bool = True) -> None:
        self.net = net.eval()
        self.card = card
        #: the registry row's name (the members' family for an ensemble) and the model's own name ('dnn-ens5')
        self.family: str = card["family"]
        self.name: str = model_name(card)
        self.material: str = card["material"]
        #: the family's registry row: what this model offers (histories, batch cost, the dense fast path)
        self.spec: Family = get_family(self.family)
        self.members: int = len(net) if isinstance(net, Ensemble) else 1
        #: where the model has seen data (analysis.models.validity); `known` False for a format-1 card
        self.validity: Validity = Validity.from_card(card)
        #: the conformal calibration of the intervals (analysis.models.calibration); None: no intervals
        self.calibration: Calibration | None = Calibration.from_card(card)
        #: lean torch forward pass exported from the same weights (rows with dense_fast_path, and the LSTM; None:
        #: the module runs every call)
        self.fast: DenseFastPath | LstmFastPath | None = None
        self.batched = "single"
        if isinstance(net, Ensemble):
            self._members, self.batched = batched_members(net, fast and self.spec.dense_fast_path)
        elif fast and self.spec.dense_fast_path:
            self.fast = DenseFastPath.from_net(self.net)
        elif fast:
            self.fast = LstmFastPath.from_net(self.net)
        if self.calibration is not None:
            scale = self.calibration.q90 / Z90
            self._scale = torch.as_tensor(scale, dtype=torch.float32)
            self._beta = torch.as_tensor(self.calibration.beta, dtype=torch.float32)
            self._sigma_const = scale.astype(np.float32)
        self.notes: list[str] = []
        if not self.validity.known:
            self.notes.append(self.validity.note)
        if self.calibration is None:
            self.notes.append(self._uncalibrated())
        for note in self.notes if card.get("format_version") == 1 else ():  # a card read from a format-1 file
            warnings.warn(note, ModelCardWarning, stacklevel=2)

    @classmethod
    def load(cls, path: Path | str, material: str | None = None, family: str | None = None) -> ForwardModel:
        """Load from a card/weights path, or from MODELS with `material` and `family` given. `family` is a model
        name: 'dnn', 'dnn-ens5', or 'dnn-ens' (the dnn ensemble with the most members); 'dnn' takes the single
        model when there is one, else the largest dnn ensemble (artifacts.resolve_name)."""
        p = Path(path)
        if p.is_dir():
            if material is None or family is None:
                raise ValueError(f"{p}: a MODELS directory needs material and family")
            # an unknown family names the known ones (not "card not found")
            p = model_paths(p, material, resolve_name(p, material, family))[1]
        net, card = load_model(p, material)
        return cls(net, card)

    @staticmethod
    def _tensor(gaits: np.ndarray) -> tuple[torch.Tensor, bool]:
        x = np.asarray(gaits, dtype=np.float32)
        single = x.ndim == 1
        return torch.from_numpy(np.ascontiguousarray(x.reshape(1, -1) if single else x)), single

    def _member_outputs(self, t: torch.Tensor) -> torch.Tensor:
        """(M, N, 2) every member's prediction, chunked for very large batches."""
        chunk = max(CHUNK // self.members, 1)
        if self.batched == "baddbmm" and len(t) <= chunk:
            return self._members(t)  # no autograd context needed (as the dense fast path): saves its cost per call
        with torch.inference_mode():
            if len(t) <= chunk:
                return self._members(t)
            return torch.cat([self._members(t[i:i + chunk]) for i in range(0, len(t), chunk)], dim=1)

    def predict(self, gaits: np.ndarray) -> np.ndarray:
        """(N, 5) or (5,) gaits -> (N, 2) or (2,) predicted cycle-mean thrust (N) and power (W), float32."""
        t, single = self._tensor(gaits)
        if self.members > 1:
            out = self._member_outputs(t).mean(dim=0).numpy()
            return out[0] if single else out
        if self.fast is not None and len(t) <= CHUNK:
            # no autograd context needed: the dense fast path's tensors and the input do not require grad (the LSTM's
            # enters inference mode itself)
            out = self.fast(t).numpy()
            return out[0] if single else out
        fwd = self.fast if self.fast is not None else self.net
        with torch.inference_mode():
            if len(t) <= CHUNK:
                out = fwd(t).numpy()
            else:
                out = np.concatenate([fwd(t[i:i + CHUNK]).numpy() for i in range(0, len(t), CHUNK)])
        return out[0] if single else out

    def predict_spread(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (N, 2), spread (N, 2)) float32: the members' mean and population std, uncalibrated; a single
        model's spread is 0."""
        t, single = self._tensor(gaits)
        if self.members > 1:
            s, mu = torch.std_mean(self._member_outputs(t), dim=0, correction=0)
            mu_np, s_np = mu.numpy(), s.numpy()
        else:
            mu_np = self.predict(t.numpy())
            s_np = np.zeros_like(mu_np)
        return (mu_np[0], s_np[0]) if single else (mu_np, s_np)

    def _uncalibrated(self) -> str:
        where = self.card.get("_path", f"{self.material}/{self.name}")
        why, fix = absence(self.card)
        return f"{where}: no prediction intervals ({why}); {fix}"

    @property
    def calibrated(self) -> bool:
        """True when the card carries a calibration (prediction intervals)."""
        return self.calibration is not None

    def predict_sigma(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(mean (N, 2), sigma (N, 2)) float32 in one batched model call: mean +- 1.645 sigma is the conformal 90 %
        interval (an ensemble's sigma follows its spread, a single model's is constant, q90 / 1.645).

        A model without a calibration (`calibrated` False: a format-1 card, or trained with no calibration split)
        returns sigma 0, the behaviour from before intervals (the mean trusted as it is; its load warned, and
        `interval` refuses)."""
        t, single = self._tensor(gaits)
        if self.calibration is None:
            mu_np = self.predict(t.numpy())
            sigma = np.zeros_like(mu_np)
        elif self.members > 1:
            s, mu = torch.std_mean(self._member_outputs(t), dim=0, correction=0)
            sigma = s.add_(self._beta).mul_(self._scale).numpy()
            mu_np = mu.numpy()
        else:
            mu_np = self.predict(t.numpy())
            sigma = np.empty_like(mu_np)
            sigma[...] = self._sigma_const
        return (mu_np[0], sigma[0]) if single else (mu_np, sigma)

    def interval(self, gaits: np.ndarray, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray]:
        """(lower (N, 2), upper (N, 2)) float32: the split-conformal interval at `level` (infinite when the
        calibration split is too small for the level). UncalibratedError when the card has no calibration."""
        if self.calibration is None:
            raise UncalibratedError(self._uncalibrated())
        q = self.calibration.q(level).astype(np.float32)
        if self.members > 1:
            mu, s = self.predict_spread(gaits)
            half = (s + self.calibration.beta.astype(np.float32)) * q
        else:
            mu = self.predict(gaits)
            half = np.broadcast_to(q, mu.shape)
        return (mu - half).astype(np.float32), (mu + half).astype(np.float32)

    def predict_history(self, gaits: np.ndarray) -> np.ndarray:
        """Families that predict histories (the lstm): (N, 5) gaits -> (N, steps, 2) thrust and power over one
        cycle (bin centres); an ensemble's is the members' mean."""
        if not self.spec.histories:
            those = [f for f in family_names() if get_family(f).histories]
            raise TypeError(f"{self.family} predicts cycle means only; histories need a family that predicts them "
                            f"({', '.join(those) or 'none registered'})")
        t = torch.from_numpy(np.ascontiguousarray(np.asarray(gaits, dtype=np.float32)))
        with torch.inference_mode():
            return self.net.history(t).numpy()  # type: ignore[operator,no-any-return]
