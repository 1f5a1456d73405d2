"""Reads a DATASET directory for the forward models: one material's gaits, histories, checksum and splits."""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.dataset import DatasetError
from analysis.dataset import dataset_checksum as checksum
from analysis.models.base import TARGETS
from domain.gait import GAIT_COLUMNS
from domain.tables import in_holdout

# (prediction never imports this module, so loading a model never imports the extraction stack behind
# analysis.dataset: analysis.models.artifacts names MaterialData for type checking only)
NOISE_COLUMNS = ("thrust_std_n", "power_std_w")


def dataset_checksum(root: Path) -> str:
    """The dataset's checksum as analysis.dataset defines it (SHA-256 over meta.json's table checksums)."""
    try:
        return checksum(root)
    except (DatasetError, KeyError, AttributeError) as exc:
        raise DatasetError(f"{root / 'meta.json'}: no usable table checksums ({exc}); re-run `finbench extract`") \
            from None


@dataclass(frozen=True)
class Split:
    """Boolean masks over a material's gaits: holdout (paper), test (random), validation and training."""

    holdout: np.ndarray
    test: np.ndarray
    val: np.ndarray
    train: np.ndarray

    def counts(self) -> dict[str, int]:
        """Number of gaits in each part."""
        return {k: int(getattr(self, k).sum()) for k in ("holdout", "test", "val", "train")}


@dataclass
class MaterialData:
    """The gaits of one material in a dataset, with their checksum and (lazily) their mean histories."""

    root: Path
    material: str
    gaits: pd.DataFrame
    checksum: str
    meta: dict

    @property
    def x(self) -> np.ndarray:
        """(N, 5) float64 static gait values in GAIT_COLUMNS order."""
        return self.gaits[list(GAIT_COLUMNS)].to_numpy(np.float64)

    @property
    def y(self) -> np.ndarray:
        """(N, 2) measured cycle means (thrust_n, power_w)."""
        return self.gaits[list(TARGETS)].to_numpy(np.float64)

    @property
    def noise(self) -> np.ndarray:
        """(N, 2) cycle-to-cycle standard deviations over the used cycles (thrust_std_n, power_std_w)."""
        return self.gaits[list(NOISE_COLUMNS)].to_numpy(np.float64)

    @cached_property
    def histories(self) -> np.ndarray:
        """(N, bins, 2) mean (cycle -1) thrust and power histories on the phase grid, rows as in `gaits`."""
        path = self.root / "histories.parquet"
        if not path.exists():
            raise DatasetError(f"{path}: missing; families that predict histories (the LSTM) need it "
                               "(re-run `finbench extract`)")
        try:
            h = pd.read_parquet(path, columns=["material", "gait_id", "cycle", "bin", "thrust_n", "power_w"],
                                filters=[("cycle", "==", -1), ("material", "==", self.material)])
        except Exception as exc:  # pyarrow: a missing column or a damaged file
            raise DatasetError(f"{path}: unreadable or missing columns ({type(exc).__name__}); "
                               "re-run `finbench extract`") from None
        h = h[h.gait_id.isin(set(self.gaits.gait_id))]
        bins = int(h["bin"].max()) + 1 if len(h) else 0
        counts = h.groupby("gait_id").size()
        if len(counts) != len(self.gaits) or (counts != bins).any():
            raise DatasetError(f"{path}: mean histories (cycle -1) missing or incomplete for some gaits of "
                               f"{self.material}; re-run `finbench extract`")
        h = h.sort_values(["gait_id", "bin"])
        arr = h[list(TARGETS)].to_numpy(np.float64).reshape(len(counts), bins, 2)
        order = pd.Index(counts.index.sort_values()).get_indexer(self.gaits.gait_id)
        return arr[order]

    def split(self, holdout: bool = True, test_fraction: float = 0.15, val_fraction: float = 0.15,
              split_seed: int = 0) -> Split:
        """Holdout (paper, if `holdout`), then a random test and validation split of the rest (seeded, by gait_id)."""
        g = self.gaits
        held = in_holdout(g.frequency_hz, g.stroke_amplitude_deg, g.pitch_amplitude_deg, g.stroke_pitch_offset_deg)
        held = held if holdout else np.zeros(len(g), bool)
        pool = np.flatnonzero(~held)
        pool = pool[np.argsort(g.gait_id.to_numpy()[pool], kind="stable")]
        perm = np.random.default_rng(split_seed).permutation(pool)
        n_test = int(round(test_fraction * len(perm)))
        n_val = int(round(val_fraction * len(perm)))
        masks = [np.zeros(len(g), bool) for _ in range(3)]
        for mask, idx in zip(masks, (perm[:n_test], perm[n_test:n_test + n_val], perm[n_test + n_val:]), strict=True):
            mask[idx] = True
        return Split(held, *masks)


def _read_gaits(root: Path) -> pd.DataFrame:
    path = root / "gaits.parquet"
    if not path.exists():
        raise DatasetError(f"{path}: not found; point at a directory written by `finbench extract`")
    try:
        gaits = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        raise DatasetError(f"{path}: unreadable Parquet ({type(exc).__name__}); re-run `finbench extract`") from None
    missing = [c for c in ("gait_id", "material", *GAIT_COLUMNS, *TARGETS, *NOISE_COLUMNS) if c not in gaits]
    if missing:
        raise DatasetError(f"{path}: missing columns {missing}; re-run `finbench extract` (docs/architecture.md)")
    return gaits


def dataset_materials(root: Path | str) -> tuple[str, ...]:
    """The materials a dataset holds (its gaits table checked as load_material checks it)."""
    return tuple(sorted(_read_gaits(Path(root)).material.unique()))


def load_material(root: Path | str, material: str | None = None) -> MaterialData:
    """The usable gaits (finite thrust and power) of one material of DATASET; `material` may be omitted if only one."""
    root = Path(root)
    path = root / "gaits.parquet"
    gaits = _read_gaits(root)
    materials = sorted(gaits.material.unique())
    if material is None:
        if len(materials) != 1:
            raise DatasetError(f"{path}: holds materials {materials}; choose one with --material")
        material = materials[0]
    if material not in materials:
        raise DatasetError(f"{path}: no gaits of material {material!r} (it holds {materials}); fix --material")
    g = gaits[gaits.material == material]
    g = g[np.isfinite(g[list(TARGETS)]).all(axis=1)].reset_index(drop=True)
    if g.gait_id.duplicated().any():
        raise DatasetError(f"{path}: gait_id repeats within material {material!r}; extract one campaign per dataset")
    g["direction"] = g["direction"].astype(np.int64)
    meta_path = root / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {}
    return MaterialData(root, material, g, dataset_checksum(root), meta)
