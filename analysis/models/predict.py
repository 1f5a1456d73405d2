"""The small API the inverse search uses: load a checked model once, then predict batches of gaits, numpy in and out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from analysis.models.artifacts import load_model, model_paths
from analysis.models.base import ForwardNet
from analysis.models.families import Family, family_names, get_family
from analysis.models.neural import DenseFastPath
from domain.gait import GAIT_COLUMNS

#: rows per forward pass for very large batches (bounds the LSTM's activation memory)
CHUNK = 32768


def gaits_array(gaits: pd.DataFrame) -> np.ndarray:
    """(N, 5) float32 array of a table with the GAIT_COLUMNS (direction 0 forward / 1 backward)."""
    return np.ascontiguousarray(gaits[list(GAIT_COLUMNS)].to_numpy(np.float32))


class ForwardModel:
    """A loaded forward model: `predict` maps gaits (N, 5) -> (N, 2) = (thrust_n, power_w).

    Columns of the input: frequency_hz, stroke_amplitude_deg, pitch_amplitude_deg, stroke_pitch_offset_deg,
    direction (commanded values). Only the forward pass runs per call: no card check, no copy when the input is
    already contiguous float32.
    """

    def __init__(self, net: ForwardNet, card: dict[str, Any], fast: bool = True) -> None:
        self.net = net.eval()
        self.card = card
        self.family: str = card["family"]
        self.material: str = card["material"]
        #: the family's registry row: what this model offers (histories, batch cost, the dense fast path)
        self.spec: Family = get_family(self.family)
        #: lean torch forward pass exported from the same weights (rows with dense_fast_path; None: torch runs
        #: every call)
        self.fast: DenseFastPath | None = (DenseFastPath.from_net(self.net) if fast and self.spec.dense_fast_path
                                           else None)

    @classmethod
    def load(cls, path: Path | str, material: str | None = None, family: str | None = None) -> ForwardModel:
        """Load from a card/weights path, or from MODELS with `material` and `family` given."""
        p = Path(path)
        if p.is_dir():
            if material is None or family is None:
                raise ValueError(f"{p}: a MODELS directory needs material and family")
            get_family(family)  # an unknown family names the known ones (not "card not found")
            p = model_paths(p, material, family)[1]
        net, card = load_model(p, material)
        return cls(net, card)

    def predict(self, gaits: np.ndarray) -> np.ndarray:
        """(N, 5) or (5,) gaits -> (N, 2) or (2,) predicted cycle-mean thrust (N) and power (W), float32."""
        x = np.asarray(gaits, dtype=np.float32)
        single = x.ndim == 1
        t = torch.from_numpy(np.ascontiguousarray(x.reshape(1, -1) if single else x))
        if self.fast is not None and len(t) <= CHUNK:
            # no autograd context needed: the fast path's tensors and the input do not require grad
            out = self.fast(t).numpy()
            return out[0] if single else out
        fwd = self.fast if self.fast is not None else self.net
        with torch.inference_mode():
            if len(t) <= CHUNK:
                out = fwd(t).numpy()
            else:
                out = np.concatenate([fwd(t[i:i + CHUNK]).numpy() for i in range(0, len(t), CHUNK)])
        return out[0] if single else out

    def predict_history(self, gaits: np.ndarray) -> np.ndarray:
        """Families that predict histories (the lstm): (N, 5) gaits -> (N, steps, 2) thrust and power over one
        cycle (bin centres)."""
        if not self.spec.histories:
            those = [f for f in family_names() if get_family(f).histories]
            raise TypeError(f"{self.family} predicts cycle means only; histories need a family that predicts them "
                            f"({', '.join(those) or 'none registered'})")
        t = torch.from_numpy(np.ascontiguousarray(np.asarray(gaits, dtype=np.float32)))
        with torch.inference_mode():
            return self.net.history(t).numpy()
