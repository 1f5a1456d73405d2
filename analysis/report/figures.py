"""The report's contour figures (matplotlib, Agg): thrust, power and figure of merit over stroke x pitch, per fin."""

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

    def at(self, material: str, frequency_hz: float, offset_deg: float) -> pd.DataFrame:
        """The gaits of one material at one frequency and stroke-pitch offset."""
        t = self.table
        return t[(t.material == material) & np.isclose(t.frequency_hz, frequency_hz)
                 & np.isclose(t.stroke_pitch_offset_deg, offset_deg)]


def measured_source(forward: pd.DataFrame) -> Source:
    """The measured gaits, drawn with tricontourf (linear on a Delaunay triangulation of the gaits)."""
    return Source(forward, False, "measured table: tricontourf (linear over a Delaunay triangulation of the gaits; "
                                  "dots mark gaits)")


def grid_source(grid: pd.DataFrame, family: str) -> Source:
    """A dense model grid (stroke and pitch by 1 deg), drawn with contourf."""
    return Source(grid, True, f"forward model '{family}' on the dense grid (1 deg): contourf")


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
        piv = d.pivot_table(index="pitch_amplitude_deg", columns="stroke_amplitude_deg", values=metric)
        mappable = ax.contourf(piv.columns, piv.index, piv.to_numpy(), levels=levels, cmap=cmap, extend="both")
    elif len(d) >= 3 and d.stroke_amplitude_deg.nunique() > 1 and d.pitch_amplitude_deg.nunique() > 1:
        mappable = ax.tricontourf(d.stroke_amplitude_deg, d.pitch_amplitude_deg, d[metric], levels=levels,
                                  cmap=cmap, extend="both")
        ax.plot(d.stroke_amplitude_deg, d.pitch_amplitude_deg, "k.", ms=2.5, alpha=0.6)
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
    width, height = 4.2 * len(materials) + 2.2, 3.4 * len(rows) + 0.9
    fig, axes = plt.subplots(len(rows), len(materials), figsize=(width, height), squeeze=False,
                             gridspec_kw={"left": 0.6 / width, "right": 1 - 1.0 / width, "top": 1 - 0.75 / height,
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
    if handles:
        fig.legend(handles[:1], labels[:1], loc="lower center", fontsize=8, facecolor="0.6")
    chars = int(38 * len(materials) + 20)
    fig.suptitle("\n".join([title, *textwrap.wrap(source.label, chars)]), fontsize=10, y=1 - 0.08 / height, va="top")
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


def save(fig: Figure, path: Path) -> Path:
    """Write a figure as PNG and free it."""
    fig.savefig(path, dpi=100, metadata={"Software": None})
    plt.close(fig)
    return path
