"""A report true on any dataset (issue 18, item 7): no ranking of one fin against itself, ties within the noise said
as ties, the frequencies chosen for the figures stated, and no suptitle running into a panel title."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import pytest

from analysis.fom import add_fom_columns
from analysis.report import figures
from analysis.report.build import build_report
from analysis.report.conclusions import (
    conclusions,
    fom_vs_frequency,
    highest_fom_fin,
    most_efficient_gait,
    thrust_and_power,
    tied,
)
from analysis.report.inputs import load_inputs
from tests.analysis.report.conftest import small_gaits
from tests.analysis.synthetic_dataset import write_synthetic_dataset


@pytest.fixture(scope="module")
def one_fin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_synthetic_dataset(tmp_path_factory.mktemp("one_fin") / "ds", material="pdms-1-10", seed=2,
                                   directions=(0,), bins=8, gaits=small_gaits())


def _two_fins(fom_a: float, fom_b: float, std: float) -> pd.DataFrame:
    """Two fins, one gait each, the same kinematics; thrust sets the figure of merit; `std` the cycle spread."""
    rows = []
    for m in ("rigid", "pdms-1-10"):
        rows.append({"material": m, "frequency_hz": 1.5, "stroke_amplitude_deg": 30.0,
                     "measured_stroke_amplitude_deg": 30.0, "pitch_amplitude_deg": 25.0,
                     "stroke_pitch_offset_deg": 0.0, "direction": 0, "flags": "", "attainable": True,
                     "power_w": 2.0, "thrust_n": 1.0, "thrust_std_n": std, "power_std_w": 0.01, "cycles_used": 5})
    df = add_fom_columns(pd.DataFrame(rows))
    scale = np.array([fom_a, fom_b]) / df.figure_of_merit_tip.to_numpy()
    df["thrust_n"] = df.thrust_n * scale
    return add_fom_columns(df.drop(columns=[c for c in df.columns if c.startswith("figure_of_merit")]))


def test_one_fin_is_never_ranked_against_itself(one_fin: Path) -> None:
    gaits = load_inputs(one_fin).gaits
    c = highest_fom_fin(gaits)
    assert c.sentence.startswith("Only one fin is in this dataset (PDMS 1:10), so fins are not ranked")
    assert c.values["ranking"] == [] and "highest" not in c.sentence
    t = thrust_and_power(gaits)
    assert "(one fin: no comparison)" in t.sentence and "highest" not in t.sentence
    for found in conclusions(gaits):  # no sentence names the fin twice as if comparing it with itself
        assert "PDMS 1:10 has the highest" not in found.sentence and "PDMS 1:10 >" not in found.sentence
        assert "for every fin" not in found.sentence


def test_values_within_the_noise_are_a_tie_not_a_ranking() -> None:
    tie = highest_fom_fin(_two_fins(0.0791, 0.0789, std=0.05))
    assert tie.values["tie"] and "tie for the highest mean figure of merit (within the noise)" in tie.sentence
    assert "rigid nylon = PDMS 1:10" in tie.sentence or "PDMS 1:10 = rigid nylon" in tie.sentence
    rounded = highest_fom_fin(_two_fins(0.07912, 0.07908, std=0.0))  # no spreads, but 0.079 and 0.079
    assert rounded.values["tie"]
    clear = highest_fom_fin(_two_fins(0.12, 0.079, std=0.001))
    assert not clear.values["tie"] and clear.sentence.startswith("rigid nylon has the highest mean figure of merit")
    assert "rigid nylon > PDMS 1:10" in clear.sentence
    assert "ties within the noise with" in most_efficient_gait(_two_fins(0.0791, 0.0789, std=0.05)).sentence
    assert "(a tie within the noise)" in thrust_and_power(_two_fins(0.0791, 0.0789, std=0.05)).sentence
    assert tied(1.0, 1.05, 0.02, 0.02) and not tied(1.0, 1.2, 0.02, 0.02)


def test_a_trend_within_the_noise_is_not_called_a_rise() -> None:
    rows = []
    for f, k in ((1.0, 0.1000), (1.5, 0.1004), (2.0, 0.1007)):
        for stroke in (20.0, 30.0):
            rows.append(("rigid", f, stroke, stroke, 25.0, 0.0, k, 2.0, 0.3, 0.05, 5))
    cols = ["material", "frequency_hz", "stroke_amplitude_deg", "measured_stroke_amplitude_deg",
            "pitch_amplitude_deg", "stroke_pitch_offset_deg", "thrust_n", "power_w", "thrust_std_n", "power_std_w",
            "cycles_used"]
    df = pd.DataFrame(rows, columns=cols).assign(direction=0, flags="", attainable=True)
    c = fom_vs_frequency(add_fom_columns(df))
    assert c.values["trend"]["rigid"] == "does not change beyond the noise"
    assert "for rigid nylon" in c.sentence


def test_the_report_states_the_frequencies_it_chose(one_fin: Path, tmp_path: Path) -> None:
    inp = load_inputs(one_fin, frequency_hz=1.75, offset_deg=0.0)  # 1.75 Hz is not in the dataset: nearest 1.5 or 2
    out, _ = build_report(inp, tmp_path / "r")
    md = (out / "report.md").read_text()
    sentence = next(ln for ln in md.splitlines() if ln.startswith("Frequencies chosen:"))
    assert "the measured frequency nearest 1.75 Hz" in sentence
    assert "the offset figure at 1.5 Hz (the paper's offset figure frequency)" in sentence
    assert "rows at every measured frequency with gaits at SPO 0° (1.5, 2 Hz)" in sentence


def _clear_of_titles(fig: plt.Figure) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    sup = fig._suptitle.get_window_extent(renderer)  # type: ignore[union-attr]
    for ax in fig.axes:
        if ax.get_title():
            assert sup.y0 > ax.title.get_window_extent(renderer).y1, ax.get_title()
    plt.close(fig)


@pytest.mark.parametrize("n_materials", [1, 2, 3])
def test_no_suptitle_overlaps_a_panel_title(one_fin: Path, n_materials: int) -> None:
    g = load_inputs(one_fin).gaits
    fwd = pd.concat([g.assign(material=m) for m in ("rigid", "pdms-1-10", "pdms-1-20")[:n_materials]])
    mats = list(fwd.material.unique())
    measured = figures.measured_source(fwd)
    dense = figures.Source(fwd, True, "forward model 'lstm' on the dense grid (1 deg): contourf; blank: outside the "
                                      "model's validity domain (trained directions, ranges, distance to data); dots: "
                                      "measured gaits")
    for src in (measured, dense):
        _clear_of_titles(figures.contour_grid(src, mats, 1.5, 0.0))
        _clear_of_titles(figures.fom_across_frequencies(src, mats, [1.5, 2.0], 0.0))
        _clear_of_titles(figures.fom_across_offsets(src, mats, [-22.5, 0.0, 45.0], 1.5))


def test_a_dataset_without_a_usable_forward_gait_is_refused_in_one_line(tmp_path: Path) -> None:
    """A dataset with no forward gait that has a figure of merit (here backward gaits only; an empty recording
    extracted with --recover gives the same) is one DatasetError naming the dataset and the fix, not an IndexError in
    the conclusions."""
    from analysis.dataset import DatasetError

    ds = write_synthetic_dataset(tmp_path / "ds", material="pdms-1-10", seed=2, directions=(1,), bins=8,
                                 gaits=small_gaits().assign(direction=1))
    with pytest.raises(DatasetError, match=r"none of its \d+ gait\(s\) is a forward gait with a figure of merit"):
        load_inputs(ds)
