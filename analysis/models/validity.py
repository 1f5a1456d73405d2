"""Where a forward model has seen data: its validity domain, recorded in the card and evaluated at search time.

A gait is *inside* a model's domain when
  1. its direction was trained (forward-only models know nothing about backward gaits),
  2. each continuous input (frequency, stroke, pitch, offset) lies within the range the training gaits of that
     direction span (no extrapolation, e.g. pitch below the smallest trained pitch), and
  3. its distance to the nearest training gait of the same direction, in inputs normalised by the paper's box
     (domain.tables.LOWER/UPPER: each input divided by the table's span), is at most `threshold`.

The threshold rule (docs/models.md, "Validity domain"): 1.1 x the larger of (a) the half-diagonal of the largest
cell of the grid the trained levels span (per input, the largest gap between consecutive distinct trained values;
every point of a complete grid's interior, its cell centres included, lies within that half-diagonal of a grid
gait) and (b) the largest nearest-neighbour distance among the training gaits (the scale of scattered data, where
(a) would be tiny). The 10 % margin keeps points whose nearest cell corner went to the test, validation or
calibration split inside.

The card stores the training gaits' four continuous inputs per direction (float32, base64: 16 bytes a gait), so the
distance is evaluated at load with a k-d tree (scipy.spatial.cKDTree), without the dataset. A card of format 1 has
no domain: `Validity.unknown` puts every gait inside and says so (`known` False, `note`).
"""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from domain.gait import GAIT_COLUMNS
from domain.tables import LOWER, UPPER

#: the continuous inputs (GAIT_COLUMNS[:4]) and the direction column's index
CONTINUOUS = tuple(GAIT_COLUMNS[:4])
#: short names of the continuous inputs for people (messages, the card's description)
SHORT = dict(zip(CONTINUOUS, ("f", "stroke", "pitch", "offset"), strict=True))
DIRECTION = 4
#: margin on the threshold rule (module docstring)
MARGIN = 1.1
#: quantiles of the training gaits' own nearest-neighbour distances recorded in the card
NN_QUANTILES = (0.5, 0.9, 0.95, 0.99, 1.0)
#: tolerance on the trained ranges, in the inputs' own units (values read back from Parquet)
RANGE_TOL = 1e-6
SPAN = UPPER - LOWER


def normalise(kin: np.ndarray) -> np.ndarray:
    """(N, 4) frequency, stroke, pitch, offset -> divided by the paper's box (0..1 over the table)."""
    return (np.asarray(kin, np.float64) - LOWER) / SPAN


def _encode(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype="<f4").tobytes()).decode("ascii")


def _decode(s: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(s), dtype="<f4").reshape(-1, len(CONTINUOUS)).astype(np.float64)


def _largest_gaps(z: np.ndarray) -> np.ndarray:
    """Per column of normalised points, the largest gap between consecutive distinct values (0 for one value)."""
    gaps = []
    for col in z.T:
        u = np.unique(np.round(col, 9))
        gaps.append(float(np.diff(u).max()) if len(u) > 1 else 0.0)
    return np.asarray(gaps)


def _nn_distances(z: np.ndarray) -> np.ndarray:
    """Each point's distance to its nearest other point (inf when it is alone)."""
    from scipy.spatial import cKDTree

    if len(z) < 2:
        return np.full(len(z), np.inf)
    d, _ = cKDTree(z).query(z, k=2)
    return d[:, 1]


def build_validity(x_train: np.ndarray) -> dict[str, Any]:
    """The card's `validity` section from the training gaits (N, 5) in GAIT_COLUMNS order."""
    x = np.asarray(x_train, np.float64)
    directions = sorted(int(d) for d in np.unique(x[:, DIRECTION]))
    per: dict[str, Any] = {}
    nn_all, cells = [], []
    for d in directions:
        kin = x[x[:, DIRECTION] == d][:, :DIRECTION]
        z = normalise(kin)
        nn = _nn_distances(z)
        gaps = _largest_gaps(z)
        nn_all.append(nn[np.isfinite(nn)])
        cells.append(0.5 * float(np.linalg.norm(gaps)))
        per[str(d)] = {
            "gaits": int(len(kin)),
            "ranges": {c: [float(kin[:, i].min()), float(kin[:, i].max())] for i, c in enumerate(CONTINUOUS)},
            "largest_gaps_normalised": [round(float(g), 6) for g in gaps],
            "points_f32_b64": _encode(kin),
        }
    nn = np.concatenate(nn_all) if nn_all else np.array([])
    nn_max = float(nn.max()) if nn.size else 0.0
    half_cell = max(cells) if cells else 0.0
    threshold = MARGIN * max(half_cell, nn_max)
    return {
        "version": 1,
        "directions": directions,
        "inputs": list(CONTINUOUS),
        "normalised_by": {"lower": [float(v) for v in LOWER], "upper": [float(v) for v in UPPER],
                          "note": "domain.tables.LOWER/UPPER: (x - lower) / (upper - lower)"},
        "distance": "Euclidean, to the nearest training gait of the same direction, normalised inputs",
        "training_nn_quantiles": {f"{q:g}": float(np.quantile(nn, q)) if nn.size else None for q in NN_QUANTILES},
        "largest_cell_half_diagonal": half_cell,
        "threshold": threshold,
        "rule": f"{MARGIN:g} x max(largest trained cell half-diagonal, largest training nearest-neighbour distance)",
        "per_direction": per,
    }


@dataclass
class Validity:
    """A model's validity domain (module docstring): `inside(gaits)`, `distance(gaits)`, `threshold`, `directions`.

    `known` is False for a card without a domain (format 1): then every gait is inside, `distance` is NaN, the
    threshold is inf and `note` says why.
    """

    directions: tuple[int, ...]
    threshold: float
    known: bool = True
    ranges: dict[int, np.ndarray] = field(default_factory=dict)  # direction -> (4, 2) min, max
    note: str = ""
    _trees: dict[int, Any] = field(default_factory=dict, repr=False)
    _index: _CellIndex | None = field(default=None, repr=False, compare=False)

    @classmethod
    def from_card(cls, card: dict[str, Any]) -> Validity:
        """The domain a card records; `unknown` when it records none (format 1)."""
        v = card.get("validity")
        if not v:
            dirs = tuple(int(d) for d in card.get("dataset", {}).get("directions", ()))
            return cls.unknown(dirs, f"{card.get('_path', 'this card')}: card format "
                                     f"{card.get('format_version')} has no validity domain; every gait counts as "
                                     f"inside (unknown); retrain with `finbench train` to record one")
        from scipy.spatial import cKDTree

        ranges, trees = {}, {}
        for key, p in v["per_direction"].items():
            d = int(key)
            ranges[d] = np.array([p["ranges"][c] for c in CONTINUOUS], np.float64)
            trees[d] = cKDTree(normalise(_decode(p["points_f32_b64"])))
        return cls(tuple(int(d) for d in v["directions"]), float(v["threshold"]), True, ranges, "", trees)

    @classmethod
    def unknown(cls, directions: tuple[int, ...] = (), note: str = "no validity domain recorded") -> Validity:
        """Every gait inside (a card without a domain)."""
        return cls(tuple(directions), float("inf"), False, {}, note)

    def distance(self, gaits: np.ndarray) -> np.ndarray:
        """(N,) distance of each gait (N, 5) to the nearest training gait of its direction (normalised inputs);
        inf for an untrained direction, NaN when the domain is unknown."""
        g = np.atleast_2d(np.asarray(gaits, np.float64))
        out = np.full(len(g), np.nan if not self.known else np.inf)
        if not self.known:
            return out
        z = normalise(g[:, :DIRECTION])
        d = np.rint(g[:, DIRECTION]).astype(np.int64)
        for direction, tree in self._trees.items():
            m = d == direction
            if m.any():
                out[m] = tree.query(z[m], k=1)[0]
        return out

    def in_ranges(self, gaits: np.ndarray) -> np.ndarray:
        """(N,) bool: the direction is trained and every continuous input lies within that direction's range."""
        g = np.atleast_2d(np.asarray(gaits, np.float64))
        if not self.known:
            return np.ones(len(g), bool)
        ok = np.zeros(len(g), bool)
        d = np.rint(g[:, DIRECTION]).astype(np.int64)
        for direction, r in self.ranges.items():
            m = d == direction
            if m.any():
                k = g[m, :DIRECTION]
                ok[m] = ((k >= r[:, 0] - RANGE_TOL) & (k <= r[:, 1] + RANGE_TOL)).all(axis=1)
        return ok

    def inside(self, gaits: np.ndarray) -> np.ndarray:
        """(N,) bool: trained direction, within the trained ranges and within `threshold` of a training gait.

        Exact, and fast for the search's small batches: the ranges are one vectorised comparison, and the
        distance rule is read from a cell index of the normalised box (`_cells`) wherever a cell lies wholly
        inside or wholly outside the threshold; only points in the cells the threshold crosses query the tree."""
        if not self.known:
            return np.ones(len(np.atleast_2d(gaits)), bool)
        g = np.atleast_2d(np.asarray(gaits, np.float64))
        if self._index is None:
            self._index = _CellIndex.build(self)
        return self._index.inside(self, g)

    def inside_reference(self, gaits: np.ndarray) -> np.ndarray:
        """`inside` by the definition (ranges, then a tree query per point): the check of the cell index."""
        if not self.known:
            return np.ones(len(np.atleast_2d(gaits)), bool)
        ok = self.in_ranges(gaits)
        if ok.any():
            g = np.atleast_2d(np.asarray(gaits, np.float64))
            ok[ok] = self.distance(g[ok]) <= self.threshold
        return ok

    def describe(self) -> str:
        """One line for people: directions, ranges, threshold (or why there is no domain)."""
        if not self.known:
            return self.note
        names = {0: "forward", 1: "backward"}
        short = tuple(SHORT.values())
        parts = []
        for d in self.directions:
            r = self.ranges[d]
            parts.append(f"{names.get(d, d)}: " + ", ".join(f"{c} {lo:g}..{hi:g}"
                                                            for c, (lo, hi) in zip(short, r, strict=True)))
        return f"trained {'; '.join(parts)}; distance to data <= {self.threshold:.3f} (normalised)"


#: cells per input of the index of the normalised box (`_CellIndex`); a cell's half-diagonal is sqrt(4) / 2 / CELLS
CELLS = 12
#: the index's margin (normalised units) on the cell's half-diagonal: covers points a rounding away from their cell
#: (the trained ranges' tolerance lets a point lie RANGE_TOL outside the box)
CELL_MARGIN = 1e-5
_OUT, _IN, _CROSSED = 0, 1, 2
_STRIDES = np.array([CELLS ** 3, CELLS ** 2, CELLS, 1], np.intp)


@dataclass
class _CellIndex:
    """The distance rule of a Validity per cell of the normalised box [0, 1]^4 (CELLS per input), per direction.

    The distance to the nearest training gait changes by at most the distance moved (it is 1-Lipschitz), so a cell
    whose centre lies within `threshold - r` of the data (r: the cell's half-diagonal plus CELL_MARGIN) is wholly
    inside, one whose centre lies beyond `threshold + r` is wholly outside, and only the cells in between
    (_CROSSED) need the tree. `zlo`/`zhi` hold each direction's trained ranges, normalised (an untrained direction:
    an empty range)."""

    cells: np.ndarray  # (2, CELLS^4) int8 per direction
    zlo: np.ndarray  # (2, 4)
    zhi: np.ndarray  # (2, 4)

    @classmethod
    def build(cls, v: Validity) -> _CellIndex:
        """Classify every cell once (one tree query of CELLS^4 centres per trained direction)."""
        axis = (np.arange(CELLS) + 0.5) / CELLS
        centres = np.stack(np.meshgrid(axis, axis, axis, axis, indexing="ij"), -1).reshape(-1, 4)
        r = np.sqrt(4.0) * 0.5 / CELLS + CELL_MARGIN
        cells = np.full((2, len(centres)), _OUT, np.int8)
        zlo = np.full((2, 4), np.inf)
        zhi = np.full((2, 4), -np.inf)
        for d, tree in v._trees.items():
            if d not in (0, 1):
                continue
            dist = tree.query(centres, k=1)[0]
            cells[d] = np.where(dist + r <= v.threshold, _IN, np.where(dist - r > v.threshold, _OUT, _CROSSED))
            zlo[d] = (v.ranges[d][:, 0] - RANGE_TOL - LOWER) / SPAN
            zhi[d] = (v.ranges[d][:, 1] + RANGE_TOL - LOWER) / SPAN
        return cls(cells, zlo, zhi)

    def inside(self, v: Validity, g: np.ndarray) -> np.ndarray:
        """Validity.inside of gaits (N, 5) float64."""
        di = np.rint(g[:, DIRECTION]).astype(np.intp)
        ok = (di == 0) | (di == 1)
        di &= 1  # any valid row for the untrained ones (ok is False there); np.clip costs 3 us a call
        z = (g[:, :DIRECTION] - LOWER) / SPAN
        r = (z >= self.zlo[di]) & (z <= self.zhi[di])
        ok &= r[:, 0] & r[:, 1] & r[:, 2] & r[:, 3]  # .all(axis=1) costs 3 us on small batches
        c = (z * CELLS).astype(np.intp)
        np.minimum(c, CELLS - 1, out=c)
        np.maximum(c, 0, out=c)
        state = self.cells[di, c @ _STRIDES]
        ok &= state != _OUT
        crossed = ok & (state == _CROSSED)
        if crossed.any():
            ok[crossed] = v.distance(g[crossed]) <= v.threshold
        return ok
