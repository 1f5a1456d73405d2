"""Dense stroke x pitch slices (1 deg) for the contours: predicted by a forward model or read from a grid file.

The tip speed of Eq. fom4 needs the *measured* stroke amplitude, which a model does not predict: it is interpolated
from the dataset's measured amplitudes (linearly over commanded stroke x pitch, and between the dataset's
frequencies; frequencies outside the dataset's range take the nearest measured one; outside the convex hull of the
measured gaits it is left undefined, never filled from the nearest gait). The commanded-amplitude figure of merit
is kept beside it.

Model predictions outside the model's validity domain (its card's trained directions, ranges and distance to data,
analysis.models.validity) are masked: `inside` False, thrust and power NaN, so the contours leave them blank.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from scipy.interpolate import griddata

from analysis.fom import figure_of_merit, tip_speed
from domain.attainable import attainable
from domain.tables import GRID_AMPLITUDES_DEG

#: the rows of the paper's frequency figure (0.25 Hz steps at SPO 0) and offset figure (11.25 deg steps at 1.5 Hz)
FREQUENCY_ROWS_HZ = (0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
OFFSET_ROWS_DEG = (-22.5, -11.25, 0.0, 11.25, 22.5, 33.75, 45.0)
OFFSET_FIGURE_FREQUENCY_HZ = 1.5
FREQUENCY_FIGURE_OFFSET_DEG = 0.0


def slice_points(frequency_hz: float, offset_deg: float) -> list[tuple[float, float]]:
    """Every (frequency, offset) slice the report draws: the 3 x 3 grid's, the frequency rows', the offset rows'."""
    pts = [(frequency_hz, offset_deg)]
    pts += [(f, FREQUENCY_FIGURE_OFFSET_DEG) for f in FREQUENCY_ROWS_HZ]
    pts += [(OFFSET_FIGURE_FREQUENCY_HZ, o) for o in OFFSET_ROWS_DEG]
    return list(dict.fromkeys(pts))


def slice_gaits(points: list[tuple[float, float]]) -> pd.DataFrame:
    """Forward gaits of the dense grid (stroke and pitch 0-55 deg by 1) at each (frequency, offset)."""
    a = np.asarray(GRID_AMPLITUDES_DEG)
    s, p = np.meshgrid(a, a, indexing="ij")
    frames = [pd.DataFrame({"frequency_hz": f, "stroke_amplitude_deg": s.ravel(), "pitch_amplitude_deg": p.ravel(),
                            "stroke_pitch_offset_deg": o, "direction": np.int8(0)}) for f, o in points]
    g = pd.concat(frames, ignore_index=True)
    g["attainable"] = attainable(g.frequency_hz, g.stroke_amplitude_deg, g.pitch_amplitude_deg)
    return g


def _measured_at(table: pd.DataFrame, stroke: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """Measured stroke amplitude of one frequency's gaits interpolated to (stroke, pitch); NaN outside their convex
    hull (no nearest-neighbour fill: it drew rectangular blocks where the data stops)."""
    pts = table[["stroke_amplitude_deg", "pitch_amplitude_deg"]].to_numpy(float)
    vals = table["measured_stroke_amplitude_deg"].to_numpy(float)
    xi = np.column_stack([stroke, pitch])
    try:
        return np.asarray(griddata(pts, vals, xi, method="linear"), float)
    except Exception:  # a degenerate set of points (one stroke or one pitch value): Qhull cannot triangulate
        exact = pd.Series(vals, index=pd.MultiIndex.from_arrays(pts.T)).groupby(level=[0, 1]).mean()
        return exact.reindex(pd.MultiIndex.from_arrays(xi.T)).to_numpy(float)  # only where measured


def measured_stroke_estimate(grid: pd.DataFrame, gaits: pd.DataFrame) -> np.ndarray:
    """For each grid gait, the measured stroke amplitude the dataset's gaits of that material suggest (see module)."""
    out = np.full(len(grid), np.nan)
    for material, idx in grid.groupby("material").groups.items():
        g = gaits[(gaits.material == material) & (gaits.direction == 0)].dropna(
            subset=["measured_stroke_amplitude_deg"])
        if g.empty:
            continue
        per = g.groupby(["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg"], as_index=False)[
            "measured_stroke_amplitude_deg"].mean()
        freqs = np.sort(per.frequency_hz.unique())
        sub = grid.loc[idx]
        for f, rows in sub.groupby("frequency_hz").groups.items():
            s, p = grid.loc[rows, "stroke_amplitude_deg"].to_numpy(), grid.loc[rows, "pitch_amplitude_deg"].to_numpy()
            fc = float(np.clip(f, freqs[0], freqs[-1]))
            lo, hi = freqs[freqs <= fc].max(), freqs[freqs >= fc].min()
            m_lo = _measured_at(per[per.frequency_hz == lo], s, p)
            w = 0.0 if hi == lo else (fc - lo) / (hi - lo)
            m = m_lo if w == 0.0 else (1 - w) * m_lo + w * _measured_at(per[per.frequency_hz == hi], s, p)
            out[grid.index.get_indexer(rows)] = np.where(np.isnan(m), np.nan, np.maximum(m, 0.0))
    return out


def add_grid_fom(grid: pd.DataFrame, gaits: pd.DataFrame, r_tip_m: float) -> pd.DataFrame:
    """Figure-of-merit columns of a predicted grid, named as in analysis.fom.add_fom_columns."""
    grid = grid.reset_index(drop=True).copy()
    grid["measured_stroke_amplitude_deg"] = measured_stroke_estimate(grid, gaits)
    f = grid.frequency_hz.to_numpy(float)
    grid["tip_speed_m_s"] = tip_speed(grid.measured_stroke_amplitude_deg, f, r_tip_m)
    grid["tip_speed_commanded_m_s"] = tip_speed(grid.stroke_amplitude_deg, f, r_tip_m)
    grid["figure_of_merit"] = figure_of_merit(grid.thrust_n, grid.power_w)
    grid["figure_of_merit_tip"] = figure_of_merit(grid.thrust_n, grid.power_w, grid.tip_speed_m_s)
    grid["figure_of_merit_tip_commanded"] = figure_of_merit(grid.thrust_n, grid.power_w, grid.tip_speed_commanded_m_s)
    return grid


def predict_slices(models: Path, family: str, materials: list[str], points: list[tuple[float, float]]) -> pd.DataFrame:
    """Predict the dense slices for each material with MODELS/<material>/<family> (analysis.models.predict), masked
    outside the model's validity domain (`inside`; thrust and power NaN there)."""
    from analysis.models.predict import ForwardModel, gaits_array

    base = slice_gaits(points)
    frames = []
    for m in materials:
        model = ForwardModel.load(models, material=m, family=family)
        x = gaits_array(base)
        pred = model.predict(x).astype(np.float64)
        frames.append(mask_outside(base.assign(material=m, family=family, thrust_n=pred[:, 0], power_w=pred[:, 1]),
                                   model.validity))
    return pd.concat(frames, ignore_index=True)


def mask_outside(grid: pd.DataFrame, validity) -> pd.DataFrame:
    """`inside` = the gait lies in the validity domain (analysis.models.validity.Validity); thrust and power NaN
    where it does not (an unknown domain, from a format-1 card, masks nothing)."""
    from analysis.models.predict import gaits_array

    inside = np.asarray(validity.inside(gaits_array(grid)), bool)
    out = grid.assign(inside=inside)
    out.loc[~inside, ["thrust_n", "power_w"]] = np.nan
    return out


def mask_grid(grid: pd.DataFrame, models: Path, family: str) -> pd.DataFrame:
    """A grid read from a file, masked per material with the validity domain of MODELS/<material>/<family>."""
    from analysis.models.artifacts import model_paths, read_card, resolve_name
    from analysis.models.validity import Validity

    parts = []
    for m, g in grid.groupby("material", sort=False):
        card = read_card(model_paths(models, str(m), resolve_name(models, str(m), family))[1])
        parts.append(mask_outside(g, Validity.from_card(card)))
    return pd.concat(parts, ignore_index=True) if parts else grid.assign(inside=np.zeros(0, bool))


#: the columns of a `finbench interpolate` grid that the report reads
GRID_COLUMNS = ("material", "family", "frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg",
                "stroke_pitch_offset_deg", "direction", "attainable", "thrust_n", "power_w")


def check_grid_file(path: Path) -> None:
    """ValueError (one line naming the file) unless `path` is a Parquet file with the grid's columns."""
    import pyarrow.parquet as pq

    try:
        names = set(pq.read_schema(path).names)
    except Exception as exc:  # pyarrow raises several kinds (ArrowInvalid, OSError) for a file that is not Parquet
        raise ValueError(f"{path}: not a Parquet file ({type(exc).__name__}); --grid expects the GRID.parquet "
                         "written by `finbench interpolate`") from None
    missing = [c for c in GRID_COLUMNS if c not in names]
    if missing:
        raise ValueError(f"{path}: a Parquet file without the grid's columns {', '.join(missing)}; --grid expects "
                         "the GRID.parquet written by `finbench interpolate`")


def read_grid_slices(path: Path, materials: list[str], points: list[tuple[float, float]]) -> pd.DataFrame:
    """The slices of a `finbench interpolate` grid (forward gaits) at the given (frequency, offset) points."""
    check_grid_file(path)
    grid = pd.read_parquet(path, columns=list(GRID_COLUMNS))
    keep = np.zeros(len(grid), bool)
    for f, o in points:
        keep |= np.isclose(grid.frequency_hz, f) & np.isclose(grid.stroke_pitch_offset_deg, o)
    grid = grid[keep & (grid.direction == 0) & grid.material.isin(materials)]
    return grid.astype({"thrust_n": np.float64, "power_w": np.float64})
