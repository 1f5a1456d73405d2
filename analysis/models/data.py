"""Reads a DATASET directory for the forward models: one material's gaits, histories, checksum and splits."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.dataset import DatasetError, read_meta, verify_table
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


#: how the prediction intervals are calibrated (docs/models.md, "Prediction intervals"): 'holdout', split conformal
#: on a seeded part of the paper's holdout gaits (whole twin groups: a gait and its backward twin on one side), never
#: trained on, the rest of the holdout kept to evaluate the intervals (`Split.evaluation`); 'planes', cross-conformal
#: over leave-one-plane-out folds (plane_folds: the model trains on every training gait, K more fits score the planes,
#: like the paper's holdout), the fallback where there is no holdout; 'random', split conformal on a random
#: calibration split of the pool (not trained on); 'none', no intervals
CAL_SCHEMES = ("holdout", "planes", "random", "none")
#: the calibration fraction each scheme uses when none is given ('holdout': of the holdout's twin groups, 'random': of
#: the non-holdout gaits; 'planes' and 'none' take none)
CAL_FRACTIONS = {"holdout": 0.5, "random": 0.15, "planes": 0.0, "none": 0.0}


#: an input takes part in the leave-one-plane-out folds when it has at least this many trained levels
FOLD_MIN_LEVELS = 4


@dataclass(frozen=True)
class Split:
    """Boolean masks over a material's gaits: holdout (paper), test (random), validation, calibration, training.

    holdout, test, validation and training are disjoint and cover every gait. The calibration gaits are a part of
    the pool (scheme 'random', taken out of training) or of the holdout (scheme 'holdout'); `evaluation` is the
    holdout less its calibration gaits, the gaits an interval's coverage is reported on."""

    holdout: np.ndarray
    test: np.ndarray
    val: np.ndarray
    train: np.ndarray
    cal: np.ndarray

    def counts(self) -> dict[str, int]:
        """Number of gaits in each part."""
        return {k: int(getattr(self, k).sum()) for k in ("holdout", "test", "val", "cal", "train")}

    @property
    def evaluation(self) -> np.ndarray:
        """The holdout gaits not used for calibration (all of the holdout unless the scheme is 'holdout')."""
        return self.holdout & ~self.cal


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
        verify_table(self.root, "histories")  # its sha256 in meta.json (issue 20)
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
              split_seed: int = 0, cal_fraction: float | None = 0.0, cal_scheme: str = "random") -> Split:
        """Holdout (paper, if `holdout`), then a random test and validation split of the rest (seeded, by gait_id),
        then the calibration gaits drawn by `cal_scheme` (`cal_fraction`; None: the scheme's CAL_FRACTIONS); the rest
        of the pool trains.

        'random': `cal_fraction` of the pool, taken out of training. 'holdout': `cal_fraction` of the holdout's twin
        groups (`holdout_calibration`); the pool, and so training, test and validation, is the same as without
        intervals. 'planes' and 'none' keep no calibration gaits ('planes' folds come from the training gaits,
        `plane_folds`). Test and validation never depend on the calibration (the same gaits for any scheme and
        fraction); with `cal_fraction` 0 the split is the one of cards without calibration.
        """
        if cal_scheme not in CAL_SCHEMES:
            raise ValueError(f"unknown calibration scheme {cal_scheme!r}; known: {', '.join(CAL_SCHEMES)}")
        frac = CAL_FRACTIONS[cal_scheme] if cal_fraction is None else float(cal_fraction)
        g = self.gaits
        held = in_holdout(g.frequency_hz, g.stroke_amplitude_deg, g.pitch_amplitude_deg, g.stroke_pitch_offset_deg)
        held = np.asarray(held, bool) if holdout else np.zeros(len(g), bool)
        pool = np.flatnonzero(~held)
        pool = pool[np.argsort(g.gait_id.to_numpy()[pool], kind="stable")]
        perm = np.random.default_rng(split_seed).permutation(pool)
        n_test = int(round(test_fraction * len(perm)))
        n_val = int(round(val_fraction * len(perm)))
        n_cal = int(round(frac * len(perm))) if cal_scheme == "random" else 0
        rest = perm[n_test + n_val:]
        cal_idx = rest[:n_cal]
        masks = [np.zeros(len(g), bool) for _ in range(4)]
        for mask, idx in zip(masks, (perm[:n_test], perm[n_test:n_test + n_val], rest, cal_idx), strict=True):
            mask[idx] = True
        masks[2] &= ~masks[3]
        if cal_scheme == "holdout":
            masks[3] = self.holdout_calibration(held, frac, split_seed)
        return Split(held, *masks)

    def twin_groups(self) -> np.ndarray:
        """(N,) int: one group number per distinct (frequency, stroke, pitch, offset), so a gait and its backward
        twin (same inputs, the other direction) share one; numbered in the inputs' sorted order."""
        keys = np.round(self.x[:, :4], 6)
        return np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)

    def holdout_calibration(self, held: np.ndarray, fraction: float, seed: int = 0) -> np.ndarray:
        """The mask of the calibration gaits drawn from the holdout `held`: round(fraction x its twin groups) groups
        chosen by a generator seeded with (seed, 17), every gait of a chosen group (a gait and its backward twin are
        correlated, so they go to the same side: calibration or evaluation). Depends on the gaits' inputs and the
        seed only, never on measured values."""
        groups = self.twin_groups()
        held_groups = np.unique(groups[held])
        n = int(round(fraction * len(held_groups)))
        chosen = np.random.default_rng([seed, 17]).permutation(held_groups)[:n]
        return held & np.isin(groups, chosen)

    def plane_folds(self, split: Split, seed: int = 0) -> list[tuple[tuple[str, float], np.ndarray]]:
        """Leave-one-plane-out calibration folds, drawn like the paper's holdout: for each continuous input with at
        least FOLD_MIN_LEVELS trained levels, the interior level (not its smallest or largest) whose removal leaves
        the smallest gap between its neighbours (box-normalised; ties broken by `seed`), and the mask of the
        training gaits on that plane. A model fitted without a fold's gaits interpolates across the missing plane
        there, as the final model does at a holdout gait. The smallest gap keeps the folds as close to the
        holdout's gaps as the trained grid allows (removing a level of the coarser trained grid always leaves a
        wider gap than the holdout's); the level count keeps at least three levels in the fold's model, as the final
        model has (the paper's offsets: -22.5, 22.5 and 45 trained, so no offset fold: one without 22.5 would
        extrapolate a curve from two levels, far harder than any holdout gait)."""
        from domain.tables import LOWER, UPPER

        rng = np.random.default_rng([seed, 16])
        folds = []
        for j, col in enumerate(GAIT_COLUMNS[:4]):
            v = self.gaits[col].to_numpy(np.float64)
            levels = np.unique(np.round(v[split.train], 6))
            if len(levels) < FOLD_MIN_LEVELS:
                continue
            gaps = (levels[2:] - levels[:-2]) / (UPPER[j] - LOWER[j])  # the gap left by removing levels[1:-1]
            best = np.flatnonzero(np.isclose(gaps, gaps.min(), rtol=1e-6, atol=1e-9))
            level = float(levels[1:-1][best[rng.integers(len(best))]])
            folds.append(((col, level), split.train & np.isclose(v, level, rtol=0.0, atol=1e-6)))
        return folds


def _read_gaits(root: Path) -> pd.DataFrame:
    path = root / "gaits.parquet"
    if not path.exists() and (root / "journal.jsonl").exists():
        raise DatasetError(f"{root}: a campaign directory, not a dataset; make one with `finbench extract {root} -o "
                           "DATASET` and point at DATASET")
    if not path.exists():
        raise DatasetError(f"{path}: not found; point at a directory written by `finbench extract`")
    verify_table(root, "gaits")  # its sha256 in meta.json (issue 20)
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
    return MaterialData(root, material, g, dataset_checksum(root), read_meta(root))
