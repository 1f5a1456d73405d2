"""`finbench sweep` checks its materials and models before any worker starts: one line, no traceback, exit 1
(issue 18: the README's `finbench sweep models --out sweep` after training one fin sat at 0/42 chunks, and with
--jobs 1 ended in a ModelLoadError traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.analysis.synthetic_dataset import write_synthetic_dataset
from tests.cli_refusal import one_error as _one_error


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


@pytest.fixture(scope="module")
def one_fin_models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("sweep")
    dataset = write_synthetic_dataset(root / "ds", material="pdms-1-10", seed=1, bins=10)
    r = finbench("train", str(dataset), "-f", "linear", "-o", "models", cwd=root)
    assert r.returncode == 0, r.stderr
    return root


@pytest.mark.parametrize("jobs", ["0", "1"])
def test_sweep_after_training_one_fin_says_which_models_are_missing(one_fin_models: Path, jobs: str) -> None:
    r = finbench("sweep", "models", "--out", f"sweep{jobs}", "--family", "linear", "--jobs", jobs, cwd=one_fin_models)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "no usable linear model for rigid, pdms-1-20 in models" in lines[0]
    assert "--materials pdms-1-10" in lines[0] and "chunk" not in r.stderr  # no worker started, no progress bar
    assert not (one_fin_models / f"sweep{jobs}").exists()


def test_sweep_refuses_an_unknown_material_and_request_set(one_fin_models: Path) -> None:
    r = finbench("sweep", "models", "--out", "s", "--family", "linear", "--materials", "steel", cwd=one_fin_models)
    assert r.returncode == 1 and "unknown material(s) steel" in r.stderr and "Traceback" not in r.stderr
    r = finbench("sweep", "models", "--out", "s", "--family", "linear", "--materials", "pdms-1-10", "--sets", "odd",
                 cwd=one_fin_models)
    assert r.returncode == 1 and "unknown request set(s) odd" in r.stderr and "Traceback" not in r.stderr


def _sweep(*args: str):  # type: ignore[no-untyped-def]
    from click.testing import CliRunner

    from bench.cli import main

    return CliRunner().invoke(main, ["sweep", *args])


@pytest.mark.parametrize("bad, says", [(["--chunk", "0"], "'--chunk': 0 is not in the range x>=1"),
                                       (["--chunk", "-4"], "'--chunk': -4 is not in the range x>=1"),
                                       (["--limit", "-1"], "'--limit': -1 is not in the range x>=1"),
                                       (["--limit", "0"], "'--limit': 0 is not in the range x>=1"),
                                       (["--jobs", "-2"], "'--jobs': -2 is not in the range x>=0"),
                                       # was numpy's traceback (expected non-negative integer), spec.json written
                                       (["--seed", "-1"], "'--seed': -1 is not in the range x>=0")])
def test_sweep_refuses_bad_counts_before_writing_anything(tmp_path: Path, bad: list[str], says: str) -> None:
    line = _one_error(_sweep("analytic", "--out", str(tmp_path / "sw4"), "--materials", "rigid", "--sets", "normal",
                             *bad))
    assert says in line
    assert not (tmp_path / "sw4").exists()


@pytest.fixture(scope="module")
def interval_models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    from tests.analysis.inverse.interval_models import linear_models

    return linear_models(tmp_path_factory.mktemp("interval_models"))


@pytest.mark.parametrize("limit", [["--risk", "1"], ["--max-spread", "0.01"]])
def test_sweep_refuses_risk_on_a_model_without_intervals(tmp_path: Path, interval_models: dict[str, Path],
                                                         limit: list[str]) -> None:
    m1 = interval_models["none"]
    line = _one_error(_sweep(str(m1), "--out", str(tmp_path / "sw"), "--family", "linear", "--materials",
                             "pdms-1-10", "--jobs", "1", *limit))
    assert f"need a model with prediction intervals; {m1} (pdms-1-10, linear) has none" in line
    assert not (tmp_path / "sw").exists()
    line = _one_error(_sweep("analytic", "--out", str(tmp_path / "sw"), "--materials", "rigid", *limit))
    assert "analytic (rigid) has none" in line and not (tmp_path / "sw").exists()


def test_sweep_refuses_a_campaign_directory_as_out(tmp_path: Path) -> None:
    from bench.journal import JOURNAL_NAME

    campaign = tmp_path / "campaign"
    campaign.mkdir()
    (campaign / JOURNAL_NAME).write_text("")
    for out in (campaign, campaign / "sweep"):
        line = _one_error(_sweep("analytic", "--out", str(out), "--materials", "rigid", "--sets", "normal"))
        assert f"the campaign directory {campaign}" in line and "nothing was written" in line
    assert sorted(p.name for p in campaign.iterdir()) == [JOURNAL_NAME]
