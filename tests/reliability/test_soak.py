"""Long-run soak: a campaign of simulated hours in fast mode, RSS of the runner and of fin-sim sampled over time."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest
from conftest import PROFILE
from helpers import rss_trend, run_sampling_rss

from bench import journal as jn

pytestmark = pytest.mark.usefixtures("fin_sim")
CYCLES = 1000 if PROFILE == "full" else 150
SOAK = """\
[campaign]
material = "rigid"
fin_id = "fin-soak"
operator = "soak"
device = "sim://rigid?seed=5&speed=max"
[gait]
cycles = {cycles}
rest_s = 1.0
settle_s = 0.2
[tare]
policy = "once"
[grid]
frequency_hz = [1.0, 1.5, 2.0]
stroke_amplitude_deg = [10, 20, 30, 40]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""
#: allowed RSS growth from the end of the first fifth to the end (MiB): far below what a leak of one block per
#: gait, or of the raw bytes, would show over these runs (tens to hundreds of MiB)
MAX_GROWTH_MIB = {"runner (python)": 25.0, "fin-sim": 2.0}


def test_soak_memory_stays_flat(tmp_path: Path, figures: dict[str, Any]) -> None:
    (tmp_path / "soak.toml").write_text(SOAK.format(cycles=CYCLES))
    proc, wall, series = run_sampling_rss([sys.executable, "-m", "bench", "run", "soak.toml", "--out", "d", "--yes"],
                                          tmp_path)
    assert proc.returncode == 0, proc.stderr[-2000:]
    state = jn.read(tmp_path / "d")
    assert state.complete
    sim_s = sum(e.samples for e in state.gaits.values()) / 1000.0
    processes = {}
    for name, points in series.items():
        assert len(points) >= 10, f"{name}: too few RSS samples ({len(points)})"
        processes[name] = rss_trend(points, wall, sim_s)
        growth = processes[name]["growth_mib"]
        assert growth < MAX_GROWTH_MIB[name], f"{name}: RSS grew {growth:.1f} MiB over the soak"
    figures["soak"] = {"simulated_h": sim_s / 3600.0, "wall_s": wall, "gaits": len(state.gaits),
                       "processes": processes}
