"""Repeat runs of one fin (issue 18): two campaigns extract into one dataset with a `run` key, repeats pool as more
cycles of the same gait (training reads them), repeatability is tabulated by `dataset show` and the report, and the
same campaign given twice is refused with one line."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.dataset import POOLED_RUN, read_meta, repeatability
from analysis.models.data import load_material

ROOT = Path(__file__).resolve().parents[2]
DAY1 = ROOT / "recordings" / "pdms-1-10" / "grid"  # committed: sample-pdms-1-10-grid, seed 1


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def one_line(r: subprocess.CompletedProcess[str]) -> str:
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("Error:")]
    assert len(lines) == 1, r.stderr
    return lines[0]


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory: pytest.TempPathFactory, fin_sim: Path) -> Path:
    """Day 2: the same sample campaign file run again on the simulated bench (another seed: another day's noise)."""
    root = tmp_path_factory.mktemp("repeat")
    text = (ROOT / "recordings" / "campaigns" / "grid.toml").read_text().replace("MATERIAL", "pdms-1-10")
    (root / "day2.toml").write_text(text.replace("seed=1", "seed=2"))
    r = finbench("run", "day2.toml", "--out", "day2", "--yes", cwd=root)
    assert r.returncode == 0, r.stderr
    r = finbench("extract", str(DAY1), "day2", "-o", "ds", "--workers", "1", cwd=root)
    assert r.returncode == 0, r.stderr
    assert "runs: 2 (sample-pdms-1-10-grid 20" in r.stdout
    assert "12 gaits measured in more than one run, pooled as more cycles of the same gait" in r.stdout
    return root


def test_two_runs_extract_into_one_dataset_with_a_run_key(two_runs: Path) -> None:
    ds = two_runs / "ds"
    meta = read_meta(ds)
    runs = sorted(meta["runs"])
    assert len(runs) == 2 and all(k.startswith("sample-pdms-1-10-grid 20") for k in runs)
    assert {v["campaign_id"] for v in meta["runs"].values()} == {"sample-pdms-1-10-grid"}
    gait_runs = pd.read_parquet(ds / "gait_runs.parquet")
    assert len(gait_runs) == 24 and sorted(gait_runs["run"].unique()) == runs
    gaits = pd.read_parquet(ds / "gaits.parquet")
    assert len(gaits) == 12 and (gaits["runs"] == 2).all() and not gaits.gait_id.duplicated().any()
    assert set(gaits["run"]) == {"; ".join(runs)}
    cycles = pd.read_parquet(ds / "cycles.parquet")
    assert sorted(cycles["run"].unique()) == runs
    # a pooled gait: the means and spreads over the used cycles of both runs
    g = gaits.iloc[0]
    used = cycles[(cycles.gait_id == g.gait_id) & cycles.used]
    assert len(used) == g.cycles_used == 10 and set(used.run) == set(runs)
    assert np.isclose(g.thrust_n, used.thrust_n.mean()) and np.isclose(g.thrust_std_n, used.thrust_n.std(ddof=1))
    hist = pd.read_parquet(ds / "histories.parquet")
    means = hist[hist.cycle == -1]
    assert set(means.run) == {POOLED_RUN} and means.groupby("gait_id").size().eq(100).all()
    # training and evaluation read the pooled rows: no "gait_id repeats" refusal, histories one per gait
    data = load_material(ds)
    assert len(data.gaits) == 12 and data.histories.shape == (12, 100, 2)


def test_repeatability_is_tabulated_by_dataset_show_and_the_report(two_runs: Path) -> None:
    table = repeatability(two_runs / "ds")
    assert len(table) == 12 and (table.runs == 2).all()
    assert {"thrust_run_sd_n", "thrust_cycle_sd_n", "thrust_ratio", "power_ratio"} <= set(table.columns)
    assert (table.thrust_run_sd_n >= 0).all() and (table.thrust_cycle_sd_n > 0).all()
    show = finbench("dataset", "show", "ds", cwd=two_runs)
    assert show.returncode == 0, show.stderr
    assert "repeatability of the 12 gaits measured in more than one run" in show.stdout
    assert "thrust_ratio" in show.stdout and "runs" in show.stdout.splitlines()[0]
    report = finbench("report", "ds", "-o", "report", cwd=two_runs)
    assert report.returncode == 0, report.stderr
    md = (two_runs / "report" / "report.md").read_text()
    section = md.split("## Repeatability")[1].split("\n## ")[0]
    assert "12 gaits were measured in more than one run" in section and "| thrust ratio |" in section
    assert section.count("| PDMS 1:10 |") == 12


def test_a_single_run_says_repeatability_cannot_be_judged(tmp_path: Path) -> None:
    r = finbench("extract", str(DAY1), "-o", "one", "--workers", "1", cwd=tmp_path)
    assert r.returncode == 0 and "runs:" not in r.stdout
    assert repeatability(tmp_path / "one").empty
    show = finbench("dataset", "show", "one", cwd=tmp_path)
    assert "repeatability: every gait was measured in one run" in show.stdout
    gaits = pd.read_parquet(tmp_path / "one" / "gaits.parquet")
    assert (gaits.runs == 1).all() and gaits.run.str.startswith("sample-pdms-1-10-grid ").all()


def test_the_same_campaign_given_twice_is_refused_with_one_line(tmp_path: Path) -> None:
    line = one_line(finbench("extract", str(DAY1), f"{DAY1}/", "-o", "x", cwd=tmp_path))
    assert "is given twice" in line
    line = one_line(finbench("extract", str(DAY1), str(next(DAY1.glob("*.mcap"))), "-o", "x", cwd=tmp_path))
    assert "are the same campaign (or one holds the other)" in line
    shutil.copytree(DAY1, tmp_path / "copy")
    line = one_line(finbench("extract", str(DAY1), "copy", "-o", "x", "--workers", "1", cwd=tmp_path))
    assert "hold the same campaign sample-pdms-1-10-grid" in line and "give it once" in line
    assert not (tmp_path / "x").exists()
