"""The report with models that know their domain: contours blank outside it (no nearest-neighbour fill), the
measured gaits drawn on them, the parity plot with the model's 90 % intervals and the coverage table."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.cli_report import report
from analysis.models.artifacts import save_model, seal_card
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from analysis.report import figures
from analysis.report.grid import measured_stroke_estimate, predict_slices, slice_points
from analysis.report.models import parity_table


@pytest.fixture(scope="module")
def quartic_models(three_fin_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A quartic model per fin (closed form: instant), intervals from leave-one-plane-out folds."""
    models = tmp_path_factory.mktemp("report_models")
    for m in ("rigid", "pdms-1-10", "pdms-1-20"):
        data = load_material(three_fin_dataset, m)
        model, rep = train(data, "quartic", TrainSettings(seed=0), progress=False)
        save_model(model, data, rep, models)
    return models


def test_model_slices_are_masked_outside_the_trained_domain(quartic_models: Path) -> None:
    # the small dataset holds 1.5 and 2 Hz, forward gaits: other frequencies are outside the trained ranges
    grid = predict_slices(quartic_models, "quartic", ["pdms-1-10"], slice_points(2.0, 0.0))
    assert "inside" in grid.columns
    low = grid[grid.frequency_hz < 1.5]
    assert len(low) and not low.inside.any() and low.thrust_n.isna().all() and low.power_w.isna().all()
    ok = grid[np.isclose(grid.frequency_hz, 2.0) & np.isclose(grid.stroke_pitch_offset_deg, 0.0)]
    assert ok.inside.all() and ok.thrust_n.notna().all()  # between the trained planes: inside


def test_no_nearest_fill_outside_the_measured_gaits() -> None:
    measured = pd.DataFrame({"material": "pdms-1-10", "frequency_hz": 2.0, "stroke_amplitude_deg": [0, 40, 0, 40.0],
                             "pitch_amplitude_deg": [15, 15, 30, 30.0], "stroke_pitch_offset_deg": 0.0, "direction": 0,
                             "measured_stroke_amplitude_deg": [0, 24, 0, 24.0]})
    grid = pd.DataFrame({"material": "pdms-1-10", "frequency_hz": 2.0, "stroke_amplitude_deg": [20.0, 20.0, 50.0],
                         "pitch_amplitude_deg": [20.0, 5.0, 20.0]})
    est = measured_stroke_estimate(grid, measured)
    assert est[0] == pytest.approx(12.0)  # inside the measured hull: linear
    assert np.isnan(est[1]) and np.isnan(est[2])  # below the smallest measured pitch, beyond the largest stroke


def test_model_contours_leave_the_masked_region_blank(quartic_models: Path, three_fin_dataset: Path,
                                                      tmp_path: Path) -> None:
    from analysis.report.grid import add_grid_fom
    from analysis.report.inputs import load_inputs

    inp = load_inputs(three_fin_dataset)
    grid = add_grid_fom(predict_slices(quartic_models, "quartic", ["pdms-1-10"], [(1.0, 0.0), (2.0, 0.0)]),
                        inp.gaits, inp.r_tip_m)
    src = figures.grid_source(grid, "quartic", inp.forward)
    assert "blank: outside the model's validity domain" in src.label and "dots: measured gaits" in src.label
    fig = figures.fom_across_frequencies(src, ["pdms-1-10"], [1.0, 2.0])
    panels = [a for a in fig.axes if a.get_label() != "<colorbar>"]
    assert not panels[0].collections  # 1 Hz: nothing drawn (outside the trained 1.5-2 Hz)
    assert panels[1].collections  # 2 Hz: the contours
    dots = [ln for ln in panels[1].get_lines() if ln.get_label() == "measured gaits"]
    assert len(dots) == 1 and len(dots[0].get_xdata()) == 16  # the 4 x 4 measured gaits at 2 Hz, SPO 0
    figures.save(fig, tmp_path / "masked.png")


def test_parity_table_and_figure_have_the_intervals(quartic_models: Path, three_fin_dataset: Path) -> None:
    table, notes = parity_table(quartic_models, "quartic", ["rigid", "pdms-1-10"], three_fin_dataset)
    assert set(table.split) <= {"test", "holdout"} and set(table.material) == {"rigid", "pdms-1-10"}
    assert (table.thrust_lo_n <= table.thrust_pred_n).all() and (table.thrust_pred_n <= table.thrust_hi_n).all()
    assert (table.power_hi_w > table.power_lo_w).all()
    assert len(notes) == 2 and "trained forward" in notes[0]
    fig = figures.parity(table, ["rigid", "pdms-1-10"])
    panels = fig.axes
    assert len(panels) == 4
    assert panels[0].get_xlabel() == "measured thrust F (N)" and panels[0].get_ylabel() == "predicted thrust F (N)"
    assert any(len(c.get_segments()) for c in panels[0].collections)  # error bars drawn


def test_report_with_models_has_the_parity_plot_and_coverage_table(quartic_models: Path, three_fin_dataset: Path,
                                                                   tmp_path: Path) -> None:
    out = tmp_path / "r"
    res = CliRunner().invoke(report, [str(three_fin_dataset), "--models", str(quartic_models), "--family", "quartic",
                                      "-o", str(out)])
    assert res.exit_code == 0, res.output
    assert (out / "figures" / "model_parity.png").is_file()
    md = (out / "report.md").read_text()
    assert "### Prediction intervals (90 %, conformal)" in md and "thrust cover" in md
    assert "Blank regions are outside the model's validity domain" in md
    assert "pdms-1-10/quartic: trained forward: f 1.5..2" in md


def test_parity_table_labels_the_calibration_gaits_apart(quartic_models: Path, three_fin_dataset: Path,
                                                         tmp_path: Path) -> None:
    """Holdout gaits that calibrated the intervals (a card's calibration.gait_ids, --calibration holdout) are not
    drawn as holdout: their coverage is the calibration's own."""
    import json
    import shutil

    models = tmp_path / "models"
    shutil.copytree(quartic_models, models)
    plain, _ = parity_table(models, "quartic", ["rigid"], three_fin_dataset)
    held = plain[plain.split == "holdout"].gait_id.tolist()
    assert len(held) >= 4
    card_path = models / "rigid" / "quartic.json"
    card = json.loads(card_path.read_text())
    card["calibration"]["gait_ids"] = held[:3]
    card_path.write_text(json.dumps(seal_card(card)))  # as `train --calibration holdout` writes it
    table, _ = parity_table(models, "quartic", ["rigid"], three_fin_dataset)
    assert sorted(table[table.split == "calibration"].gait_id) == sorted(held[:3])
    assert (table.split == "holdout").sum() == len(held) - 3
    assert (table.split == "test").sum() == (plain.split == "test").sum()
    legend = [t.get_text() for t in figures.parity(table, ["rigid"]).axes[0].get_legend().get_texts()]
    assert any(t.startswith("calibration (3 gaits)") for t in legend)
