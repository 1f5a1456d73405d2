"""`finbench report` end to end on a small dataset: files, local-only HTML, stated inputs, refusals, --models."""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest
from click.testing import CliRunner

from analysis.cli_report import report
from analysis.dataset import dataset_checksum
from analysis.fom import R_TIP_M
from analysis.models.artifacts import save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from analysis.report.inputs import load_inputs
from tests.cli_refusal import one_error

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _run(*args: str) -> tuple[int, str]:
    res = CliRunner().invoke(report, list(args))
    return res.exit_code, res.output


def _error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("Error")]


def _local_only(html: str, root: Path) -> None:
    refs = re.findall(r"""(?:src|href)\s*=\s*['"]([^'"]*)['"]""", html)
    assert refs, "the report embeds its figures"
    for ref in refs:
        assert ref.startswith("data:image/png;base64,") or (root / ref).is_file(), ref[:80]
    assert "<script" not in html.lower()
    assert not re.search(r"https?://", html), "nothing may need the network"


@pytest.fixture(scope="module")
def built(three_fin_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("reports") / "r1"
    code, text = _run(str(three_fin_dataset), "-o", str(out))
    assert code == 0, text
    return out


def test_report_files_and_local_html(built: Path, three_fin_dataset: Path) -> None:
    html = (built / "report.html").read_text()
    _local_only(html, built)
    pngs = sorted((built / "figures").glob("*.png"))
    assert [p.name for p in pngs] == ["measured_contours_f2_spo0.png", "measured_fom_frequencies.png",
                                      "measured_fom_offsets.png"]
    md = (built / "report.md").read_text()
    for p in pngs:
        assert p.read_bytes()[:8] == PNG_MAGIC
        assert f"(figures/{p.name})" in md
    assert html.count("data:image/png;base64,") == len(pngs)
    # the inputs are stated, so two reports can be compared
    assert dataset_checksum(three_fin_dataset) in html and dataset_checksum(three_fin_dataset) in md
    for heading in ("Conclusions", "Material comparison", "Best gaits", "Quality flags", "Figure of merit"):
        assert f"## {heading}" in md
    assert "r_tip (m)" in md and "0.18125" in md


def test_refuses_non_empty_out_and_bad_dataset(built: Path, tmp_path: Path) -> None:
    before = (built / "report.html").read_bytes()
    code, text = _run(str(tmp_path), "-o", str(built))
    assert code == 1 and _error_lines(text) == [f"Error: {built}: exists and is not empty; choose a new -o directory "
                                                "or remove it"]
    assert (built / "report.html").read_bytes() == before
    code, text = _run(str(tmp_path / "nope"), "-o", str(tmp_path / "r"))
    assert code == 1 and len(_error_lines(text)) == 1 and "not a dataset (no meta.json)" in _error_lines(text)[0]
    assert not (tmp_path / "r").exists()


def test_r_tip_changes_the_tip_figure_of_merit(three_fin_dataset: Path) -> None:
    default = load_inputs(three_fin_dataset)
    doubled = load_inputs(three_fin_dataset, r_tip_m=2 * R_TIP_M)
    assert doubled.settings()["r_tip (m)"] == "0.3625 from command line (--r-tip)"
    ok = default.gaits.figure_of_merit_tip.notna()
    assert ok.sum() > 100
    assert doubled.gaits.figure_of_merit_tip[ok].to_numpy() == pytest.approx(2 * default.gaits.figure_of_merit_tip[ok])
    assert doubled.gaits.figure_of_merit[ok].to_numpy() == pytest.approx(default.gaits.figure_of_merit[ok])  # v = 1


def test_with_models(three_fin_dataset: Path, tmp_path: Path) -> None:
    models = tmp_path / "models"
    data = load_material(three_fin_dataset, "pdms-1-10")  # one fin keeps the test fast; the others say "too few"
    model, rep = train(data, "quartic", TrainSettings(seed=0), progress=False)
    save_model(model, data, rep, models)
    out = tmp_path / "rm"
    code, text = _run(str(three_fin_dataset), "--models", str(models), "--family", "dnn", "-o", str(out))
    assert code == 0, text
    assert "contours from quartic" in text  # dnn is missing: the family present is used and said
    assert (out / "figures" / "model_contours_f2_spo0.png").is_file()
    md = (out / "report.md").read_text()
    assert "## Forward models" in md and "| quartic |" in md and "trained on this dataset" in md
    assert "## Contours (model)" in md and "forward model quartic" in md
    _local_only((out / "report.html").read_text(), out)


@pytest.mark.parametrize(("option", "value", "why"), [
    ("--r-tip", "-1", "-1: the stroke axis to fin tip distance must be a finite length > 0 m; give it in metres "
                      "(the default is 0.18125)"),
    ("--r-tip", "0", "0: the stroke axis"),
    ("--r-tip", "nan", "nan: the stroke axis"),
    ("--r-tip", "inf", "inf: the stroke axis"),
    ("--frequency", "nan", "nan Hz is not a frequency a gait can have; give a finite value in 0.1..3 Hz (the "
                           "device's SET_GAIT limits)"),
    ("--frequency", "inf", "inf Hz is not a frequency"),
    ("--frequency", "0", "0 Hz is not a frequency"),
    ("--frequency", "5", "5 Hz is not a frequency"),
    ("--offset", "nan", "nan deg is not a stroke-pitch offset a gait can have; give a finite value in -90..90 deg"),
    ("--offset", "100", "100 deg is not a stroke-pitch offset"),
])
def test_refuses_a_bad_number_in_one_line(three_fin_dataset: Path, tmp_path: Path, option: str, value: str,
                                          why: str) -> None:
    out = tmp_path / "r"
    res = CliRunner().invoke(report, [str(three_fin_dataset), option, value, "-o", str(out)])
    assert one_error(res).startswith(f"Error: Invalid value for '{option}': {why}")
    assert not out.exists()


def test_refuses_an_unknown_family_in_one_line(three_fin_dataset: Path, tmp_path: Path) -> None:
    out = tmp_path / "r"  # a mistyped family was built from another family, exit 0 (evaluate/interpolate refuse it)
    res = CliRunner().invoke(report, [str(three_fin_dataset), "--models", str(tmp_path), "--family", "lstn",
                                      "-o", str(out)])
    assert one_error(res) == ("Error: Invalid value for '--family': unknown model family 'lstn'; known families: "
                              "linear, quartic, mlp, cnn, dnn, lstm")
    assert not out.exists()


def test_refuses_a_grid_that_is_not_a_grid_in_one_line(three_fin_dataset: Path, tmp_path: Path) -> None:
    models = tmp_path / "models"
    data = load_material(three_fin_dataset, "pdms-1-10")
    model, rep = train(data, "quartic", TrainSettings(seed=0), progress=False)
    save_model(model, data, rep, models)
    toml, other = tmp_path / "c.toml", tmp_path / "other.parquet"
    toml.write_text('[campaign]\nmaterial = "rigid"\n')
    pd.DataFrame({"thrust_n": [1.0]}).to_parquet(other)
    expects = "--grid expects the GRID.parquet written by `finbench interpolate`"
    for grid, why in ((toml, "not a Parquet file (ArrowInvalid)"),
                      (other, "a Parquet file without the grid's columns material, family, frequency_hz")):
        out = tmp_path / "r"
        res = CliRunner().invoke(report, [str(three_fin_dataset), "--models", str(models), "--grid", str(grid),
                                          "-o", str(out)])
        line = one_error(res)
        assert line.startswith(f"Error: {grid}: {why}") and line.endswith(expects), line
        assert not out.exists()
