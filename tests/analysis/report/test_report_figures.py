"""Contour figures: panels' axes labelled with units, colour bars labelled, Eq. 1's boundary drawn; grid helpers."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from analysis.report import figures
from analysis.report.grid import add_grid_fom, measured_stroke_estimate, slice_gaits, slice_points
from analysis.report.inputs import load_inputs
from domain.materials import MATERIALS

MATS = list(MATERIALS)


def _panels_and_bars(fig: Figure) -> tuple[list, list]:
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    bars = [a for a in fig.axes if a.get_label() == "<colorbar>"]
    return panels, bars


def _check_labels(fig: Figure, n_panels: int, n_bars: int) -> None:
    panels, bars = _panels_and_bars(fig)
    assert len(panels) == n_panels and len(bars) == n_bars
    for ax in panels:
        assert ax.get_xlabel() == "commanded stroke amplitude Φ (deg)"
        assert ax.get_ylabel() == "commanded pitch amplitude Θ (deg)"
        assert ax.get_title()
    for bar in bars:
        label = bar.get_ylabel()
        assert label and ("(N)" in label or "(W)" in label or "(-)" in label), label


def _boundary_x(ax) -> list[float]:
    return [float(line.get_xdata()[0]) for line in ax.get_lines() if line.get_linestyle() == "--"]


def test_contour_grid_labels_and_boundary(three_fin_dataset: Path) -> None:
    src = figures.measured_source(load_inputs(three_fin_dataset).forward)
    fig = figures.contour_grid(src, MATS, 2.0, 0.0)
    _check_labels(fig, 9, 3)  # one colour bar per row: thrust, power, figure of merit
    bars = _panels_and_bars(fig)[1]
    names = [b.get_ylabel().split(" (")[0] for b in bars]
    assert names == ["mean thrust F", "mean power P", "figure of merit η = F v / P"]
    # Eq. 1 at 2 Hz: stroke < 97 - 60 = 37 deg (vertical dashed line at x = 37), pitch < 75 - 52 = 23 deg
    ax = _panels_and_bars(fig)[0][0]
    assert 37.0 in _boundary_x(ax)
    assert any(np.allclose(line.get_ydata(), 23.0) for line in ax.get_lines() if line.get_linestyle() == "--")
    assert "tricontourf" in fig.get_suptitle()
    figures.save(fig, Path(three_fin_dataset).parent / "grid.png")


def test_rows_across_frequencies_and_offsets_share_one_bar(three_fin_dataset: Path) -> None:
    src = figures.measured_source(load_inputs(three_fin_dataset).forward)
    _check_labels(figures.fom_across_frequencies(src, MATS, [1.5, 2.0]), 6, 1)
    fig = figures.fom_across_offsets(src, MATS, [-22.5, 0.0, 45.0], 1.5)
    _check_labels(fig, 9, 1)
    # at 1.5 Hz Eq. 1 allows stroke < 52 deg
    assert 52.0 in _boundary_x(_panels_and_bars(fig)[0][0])


def test_empty_slice_still_labelled(three_fin_dataset: Path) -> None:
    src = figures.measured_source(load_inputs(three_fin_dataset).forward)
    fig = figures.contour_grid(src, MATS, 0.75, 0.0)  # no gaits at 0.75 Hz in the small dataset
    _check_labels(fig, 9, 3)
    assert any("too few to contour" in t.get_text() for t in _panels_and_bars(fig)[0][0].texts)


def _measured_table() -> pd.DataFrame:
    rows = []
    for f, ratio in ((1.5, 0.8), (2.0, 0.6)):
        for s in (0.0, 20.0, 40.0):
            for p in (0.0, 30.0):
                rows.append(("pdms-1-10", f, s, p, 0.0, 0, ratio * s))
    return pd.DataFrame(rows, columns=["material", "frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg",
                                       "stroke_pitch_offset_deg", "direction", "measured_stroke_amplitude_deg"])


def test_measured_stroke_estimate_interpolates_between_frequencies() -> None:
    grid = pd.DataFrame({"material": "pdms-1-10", "frequency_hz": [1.75, 1.5, 0.75, 2.0],
                         "stroke_amplitude_deg": [20.0, 30.0, 20.0, 40.0], "pitch_amplitude_deg": [15.0] * 4})
    est = measured_stroke_estimate(grid, _measured_table())
    # 1.75 Hz is half-way: (0.8 + 0.6) / 2 * 20 = 14; 1.5 Hz: 0.8 * 30 = 24 (linear in stroke);
    # 0.75 Hz lies outside the dataset: nearest frequency 1.5 Hz, 0.8 * 20 = 16; 2 Hz: 0.6 * 40 = 24
    assert est == pytest.approx([14.0, 24.0, 16.0, 24.0])


def test_dense_grid_fom_and_contours() -> None:
    pts = slice_points(2.0, 0.0)
    assert (2.0, 0.0) in pts and (1.5, -22.5) in pts and (0.75, 0.0) in pts and len(pts) == len(set(pts))
    g = slice_gaits([(2.0, 0.0)])
    assert len(g) == 56 * 56 and g.attainable.sum() == 37 * 23
    g = g.assign(material="pdms-1-10", thrust_n=g.stroke_amplitude_deg / 40.0, power_w=1.0 + g.pitch_amplitude_deg / 10)
    out = add_grid_fom(g, _measured_table(), 0.18125)
    row = out[(out.stroke_amplitude_deg == 40) & (out.pitch_amplitude_deg == 0)].iloc[0]
    # measured 0.6 * 40 = 24 deg at 2 Hz: v = 2 pi (96/360) 0.18125 * 2 = 0.607375; eta = 1.0 * 0.607375 / 1.0
    assert row.figure_of_merit_tip == pytest.approx(0.607375, abs=1e-5)
    assert row.figure_of_merit_tip_commanded > row.figure_of_merit_tip
    fig = figures.contour_grid(figures.grid_source(out, "dnn"), ["pdms-1-10"], 2.0, 0.0)
    _check_labels(fig, 3, 3)
    assert "contourf" in fig.get_suptitle() and "dnn" in fig.get_suptitle()
