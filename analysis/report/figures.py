"""The report's figures (matplotlib, Agg): thrust, power and figure of merit over stroke x pitch, per fin (model
contours blank outside the model's validity domain, the measured gaits drawn on them), and the parity plot of a
model against the measured gaits with its 90 % intervals as error bars."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from analysis.report.inputs import material_label  # noqa: E402
from domain.attainable import describe, limits  # noqa: E402

X_LABEL = "commanded stroke amplitude Φ (deg)"
Y_LABEL = "commanded pitch amplitude Θ (deg)"
#: metric column -> (colour-bar label with units, colour map)
METRICS = {
    "thrust_n": ("mean thrust F (N)", "viridis"),
    "power_w": ("mean power P (W)", "magma"),
    "figure_of_merit_tip": ("figure of merit η = F v / P (-), v: tip speed, measured Φ", "viridis"),
    "figure_of_merit_tip_commanded": ("figure of merit η (-), v from commanded Φ", "viridis"),
    "figure_of_merit": ("figure of merit η (-), v = 1 m/s", "viridis"),
}
AMPLITUDE_MAX_DEG = 55.0


@dataclass(frozen=True)
class Source:
    """Where a figure's values come from: the measured table (triangulated) or a dense model grid."""

    table: pd.DataFrame  # forward gaits with the METRICS columns
    dense: bool  # True: a 1-deg stroke x pitch grid (contourf); False: scattered measured gaits (tricontourf)
    label: str  # said in every figure's title
    points: pd.DataFrame | None = None  # dense only: the measured forward gaits, drawn as dots on the contours

    def at(self, material: str, frequency_hz: float, offset_deg: float) -> pd.DataFrame:
        """The gaits of one material at one frequency and stroke-pitch offset."""
        t = self.table
        return t[(t.material == material) & np.isclose(t.frequency_hz, frequency_hz)
                 & np.isclose(t.stroke_pitch_offset_deg, offset_deg)]


def measured_source(forward: pd.DataFrame) -> Source:
    """The measured gaits, drawn with tricontourf (linear on a Delaunay triangulation of the gaits)."""
    return Source(forward, False, "measured table: tricontourf (linear over a Delaunay triangulation of the gaits; "
                                  "dots mark gaits)")


def grid_source(grid: pd.DataFrame, family: str, measured: pd.DataFrame | None = None) -> Source:
    """A dense model grid (stroke and pitch by 1 deg), drawn with contourf; blank where the grid's values are NaN
    (outside the model's validity domain); `measured` gaits drawn on it as dots."""
    label = f"forward model '{family}' on the dense grid (1 deg): contourf"
    if "inside" in grid.columns:
        label += "; blank: outside the model's validity domain (trained directions, ranges, distance to data)"
    if measured is not None:
        label += "; dots: measured gaits"
    return Source(grid, True, label, measured)


def attainable_limits(frequency_hz: float) -> tuple[float, float]:
    """Eq. 1's (stroke, pitch) limits at a frequency, in degrees (domain.attainable)."""
    s_max, p_max = limits(frequency_hz)
    return float(s_max), float(p_max)


def draw_boundary(ax: Axes, frequency_hz: float) -> None:
    """Eq. 1's attainable region at `frequency_hz`: the corner of its stroke and pitch limits (dashed)."""
    s_max, p_max = attainable_limits(frequency_hz)
    top = AMPLITUDE_MAX_DEG
    kw = {"color": "white", "lw": 1.6, "ls": "--"}
    label = f"Eq. 1 attainable limit ({describe()})"
    if s_max <= top:
        ax.plot([s_max, s_max], [0, min(p_max, top)], **kw, label=label)
        label = None
    if p_max <= top:
        ax.plot([0, min(s_max, top)], [p_max, p_max], **kw, label=label)


def _levels(values: list[np.ndarray], n: int = 14) -> np.ndarray:
    v = np.concatenate([np.asarray(x, float) for x in values]) if values else np.array([])
    v = v[np.isfinite(v)]
    if v.size == 0 or np.isclose(v.min(), v.max()):
        c = float(v[0]) if v.size else 0.0
        return np.array([c - 1e-3, c, c + 1e-3])
    return MaxNLocator(n).tick_values(v.min(), v.max())


def _panel(ax: Axes, source: Source, df: pd.DataFrame, metric: str, levels: np.ndarray, frequency_hz: float):
    """One contour panel; returns the mappable (None when the slice has too few gaits to contour)."""
    cmap = METRICS[metric][1]
    mappable = None
    d = df.dropna(subset=[metric])
    if source.dense and len(d) >= 4:
        # reindex on the slice's whole stroke x pitch grid: masked (NaN) points stay blank, never interpolated over
        full = df.pivot_table(index="pitch_amplitude_deg", columns="stroke_amplitude_deg", values=metric,
                              dropna=False)
        mappable = ax.contourf(full.columns, full.index, np.ma.masked_invalid(full.to_numpy(float)), levels=levels,
                               cmap=cmap, extend="both")
        if source.points is not None:
            pts = source.points
            m = pts[(pts.material == df.material.iloc[0]) & np.isclose(pts.frequency_hz, frequency_hz)
                    & np.isclose(pts.stroke_pitch_offset_deg, df.stroke_pitch_offset_deg.iloc[0])]
            ax.plot(m.stroke_amplitude_deg, m.pitch_amplitude_deg, "o", ms=3, mfc="white", mec="black", mew=0.6,
                    label="measured gaits")
    elif len(d) >= 3 and d.stroke_amplitude_deg.nunique() > 1 and d.pitch_amplitude_deg.nunique() > 1:
        mappable = ax.tricontourf(d.stroke_amplitude_deg, d.pitch_amplitude_deg, d[metric], levels=levels,
                                  cmap=cmap, extend="both")
        ax.plot(d.stroke_amplitude_deg, d.pitch_amplitude_deg, "k.", ms=2.5, alpha=0.6)
    elif source.dense and len(df) and "inside" in df.columns and not df["inside"].any():
        ax.text(0.5, 0.5, "outside the model's validity domain\n(no training data near this slice)", ha="center",
                va="center", transform=ax.transAxes, fontsize=9)
    else:
        ax.text(0.5, 0.5, f"{len(d)} gaits: too few to contour", ha="center", va="center", transform=ax.transAxes)
    draw_boundary(ax, frequency_hz)
    ax.set_xlim(-1, AMPLITUDE_MAX_DEG + 1)
    ax.set_ylim(-1, AMPLITUDE_MAX_DEG + 1)
    ax.set_xlabel(X_LABEL, fontsize=8)
    ax.set_ylabel(Y_LABEL, fontsize=8)
    ax.tick_params(labelsize=7)
    return mappable


def _colourbar(fig: Figure, mappable, axes: list[Axes], label: str) -> None:
    if mappable is None:  # nothing drawn in this row: a labelled empty bar still names the quantity
        mappable = plt.cm.ScalarMappable(cmap="viridis")
    cb = fig.colorbar(mappable, ax=axes, shrink=0.9, pad=0.015, fraction=0.04 if len(axes) <= 3 else 0.025)
    cb.set_label(label, fontsize=8)
    cb.ax.tick_params(labelsize=7)


def _grid(source: Source, materials: list[str], rows: list[tuple[str, float, float, str]], title: str,
          shared_scale: bool) -> Figure:
    """rows x materials panels; each row is (metric, frequency, offset, row label)."""
    # a fixed layout: matplotlib's constrained layout would double the drawing time of these many-panel figures
    # the suptitle's lines set the top margin (0.18 in per 10 pt line below 0.08 in, then 0.32 in for the first
    # row's panel titles), so a narrow one-fin figure with a wrapped source label never runs into them
    head = [title, *textwrap.wrap(source.label, int(38 * len(materials) + 20))]
    top_in = 0.08 + 0.18 * len(head) + 0.32
    width, height = 4.2 * len(materials) + 2.2, 3.4 * len(rows) + 0.15 + top_in
    fig, axes = plt.subplots(len(rows), len(materials), figsize=(width, height), squeeze=False,
                             gridspec_kw={"left": 0.6 / width, "right": 1 - 1.0 / width, "top": 1 - top_in / height,
                                          "bottom": 0.85 / height, "hspace": 0.42, "wspace": 0.27})
    slices = [[source.at(m, f, o) for m in materials] for _, f, o, _ in rows]
    all_levels = _levels([s[metric] for (metric, *_), row in zip(rows, slices, strict=True) for s in row])
    last = None
    for i, ((metric, f, _o, row_label), row) in enumerate(zip(rows, slices, strict=True)):
        levels = all_levels if shared_scale else _levels([s[metric] for s in row])
        mappable = None
        for j, (m, df) in enumerate(zip(materials, row, strict=True)):
            mappable = _panel(axes[i, j], source, df, metric, levels, f) or mappable
            axes[i, j].set_title(f"{material_label(m)}: {row_label}", fontsize=9)
        last = mappable or last
        if not shared_scale:
            _colourbar(fig, mappable, list(axes[i]), METRICS[metric][0])
    if shared_scale:
        _colourbar(fig, last, list(axes.ravel()), METRICS[rows[0][0]][0])
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:  # Eq. 1's limit, and the measured gaits on model contours
        fig.legend(handles[:2], labels[:2], loc="lower center", fontsize=8, facecolor="0.6", ncols=2)
    fig.suptitle("\n".join(head), fontsize=10, y=1 - 0.08 / height, va="top")
    return fig


def contour_grid(source: Source, materials: list[str], frequency_hz: float, offset_deg: float) -> Figure:
    """The paper's 3 x 3 figure: thrust, power and figure of merit (rows) per material (columns) at one f and SPO."""
    where = f"{frequency_hz:g} Hz, SPO {offset_deg:g}°"
    rows = [(metric, frequency_hz, offset_deg, where) for metric in ("thrust_n", "power_w", "figure_of_merit_tip")]
    return _grid(source, materials, rows, f"Thrust, power and figure of merit at {where} (forward gaits)", False)


def fom_across_frequencies(source: Source, materials: list[str], frequencies_hz: list[float],
                           offset_deg: float = 0.0) -> Figure:
    """Figure of merit per material (columns) at each frequency (rows), one SPO, one colour scale."""
    rows = [("figure_of_merit_tip", f, offset_deg, f"{f:g} Hz, SPO {offset_deg:g}°") for f in frequencies_hz]
    return _grid(source, materials, rows, f"Figure of merit across frequencies at SPO {offset_deg:g}°", True)


def fom_across_offsets(source: Source, materials: list[str], offsets_deg: list[float],
                       frequency_hz: float = 1.5) -> Figure:
    """Figure of merit per material (columns) at each stroke-pitch offset (rows), one frequency, one colour scale."""
    rows = [("figure_of_merit_tip", frequency_hz, o, f"{frequency_hz:g} Hz, SPO {o:g}°") for o in offsets_deg]
    return _grid(source, materials, rows, f"Figure of merit across stroke-pitch offsets at {frequency_hz:g} Hz", True)


def parity(table: pd.DataFrame, materials: list[str], coverage: pd.DataFrame | None = None) -> Figure:
    """Measured (x) against predicted (y) thrust and power (rows) per fin (columns), for the model's test split and
    the paper's holdout; error bars: the model's 90 % prediction interval (none without a calibration). Titles give
    the holdout coverage where `coverage` (evaluation rows) has it."""
    width, height = 4.2 * len(materials) + 1.2, 8.2
    fig, axes = plt.subplots(2, len(materials), figsize=(width, height), squeeze=False,
                             gridspec_kw={"left": 0.7 / width, "right": 1 - 0.2 / width, "top": 1 - 0.9 / height,
                                          "bottom": 0.75 / height, "hspace": 0.35, "wspace": 0.3})
    colours = {"test": "tab:blue", "holdout": "tab:orange", "calibration": "tab:gray"}
    quantities = (("thrust", "n", "thrust F (N)"), ("power", "w", "power P (W)"))
    for j, m in enumerate(materials):
        t = table[table.material == m]
        for i, (q, unit, label) in enumerate(quantities):
            ax = axes[i, j]
            if t.empty:
                ax.text(0.5, 0.5, "no model", ha="center", va="center", transform=ax.transAxes)
                continue
            meas, pred = t[f"{q}_{unit}"].to_numpy(float), t[f"{q}_pred_{unit}"].to_numpy(float)
            lo, hi = t[f"{q}_lo_{unit}"].to_numpy(float), t[f"{q}_hi_{unit}"].to_numpy(float)
            for split, c in colours.items():
                k = (t.split == split).to_numpy()
                if not k.any():
                    continue
                yerr = None
                if np.isfinite(lo[k]).all():
                    yerr = np.vstack([pred[k] - lo[k], hi[k] - pred[k]])
                ax.errorbar(meas[k], pred[k], yerr=yerr, fmt="o", ms=2.2, color=c, ecolor=c, elinewidth=0.5,
                            alpha=0.55, label=f"{split} ({int(k.sum())} gaits)")
            span = [np.nanmin([meas.min(), pred.min()]), np.nanmax([meas.max(), pred.max()])]
            ax.plot(span, span, "k-", lw=0.8, label="predicted = measured")
            ax.set_xlabel(f"measured {label}", fontsize=8)
            ax.set_ylabel(f"predicted {label}", fontsize=8)
            ax.tick_params(labelsize=7)
            title = f"{material_label(m)}: {q} ({t.model.iloc[0]})"
            if coverage is not None and len(coverage):
                c = coverage[(coverage.material == m) & (coverage.split == "holdout")]
                if len(c) and np.isfinite(c[f"{q}_cover90"].iloc[0]):
                    title += f"\nholdout: {100 * c[f'{q}_cover90'].iloc[0]:.1f} % inside the 90 % interval"
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("Parity: predicted against measured, error bars the model's 90 % prediction interval (conformal; "
                 "docs/models.md)", fontsize=10, y=1 - 0.15 / height, va="top")
    return fig


def save(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG and free it."""
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path
