"""The short adaptive benchmark end to end on sim:// (1 fin, 1 seed, a 54-gait table): measured through the real
runner, the planners run against the measured pool, a model trained and scored at every learning-curve point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench import journal as jn

pytestmark = pytest.mark.usefixtures("fin_sim")
ROOT = Path(__file__).resolve().parents[2]


def test_short_benchmark_runs_every_strategy_and_prints_its_figures(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, str(ROOT / "tests" / "benchmarks" / "bench_adaptive.py"), "--short",
                           "--fins", "pdms-1-10", "--cache", str(tmp_path)], capture_output=True, text=True,
                          timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "acquisition step: p95" in proc.stdout and "tank time" in proc.stdout
    for part, n in (("table", 54), ("eval", 40)):  # measured on fin-sim through the runner, one file per gait
        state = jn.read(tmp_path / "pdms-1-10" / part)
        assert state.complete and len(state.gaits) == n
        assert len(list((tmp_path / "pdms-1-10" / part).glob("*.mcap"))) == n
    out = json.loads((tmp_path / "results.json").read_text())
    rows = out["results"]["pdms-1-10"]["rows"]
    assert {r["strategy"] for r in rows} == {"adaptive", "random", "full"}
    assert all(0 < r["thrust_mae_n"] < 5 and 0 < r["power_mae_w"] < 20 for r in rows)
    f = out["summary"]["fins"]["pdms-1-10"]
    assert f["budget"] == 14 and f["full_tank_s"] > f["adaptive_tank_s"] > 0
    assert len(out["acquisition_s"]) == 14 - 6  # the steps after the 6-gait seed design
