"""`finbench sweep` checks its materials and models before any worker starts: one line, no traceback, exit 1
(issue 18: the README's `finbench sweep models --out sweep` after training one fin sat at 0/42 chunks, and with
--jobs 1 ended in a ModelLoadError traceback)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tests.analysis.synthetic_dataset import write_synthetic_dataset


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
