"""Long-run soak: a campaign of simulated hours in fast mode, RSS of the runner and of fin-sim sampled over time."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import PROFILE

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


def _rss_mib(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_soak_memory_stays_flat(tmp_path: Path, figures: dict[str, Any]) -> None:
    (tmp_path / "soak.toml").write_text(SOAK.format(cycles=CYCLES))
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", "soak.toml", "--out", "d", "--yes"],
                            cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    series: dict[str, list[tuple[float, float]]] = {name: [] for name in MAX_GROWTH_MIB}
    for _ in range(200000):  # bounded: at most ~55 h of sampling
        if proc.poll() is not None:
            break
        now = time.monotonic() - t0
        runner = _rss_mib(proc.pid)
        if runner is not None:
            series["runner (python)"].append((now, runner))
        sims = [c for c in _children(proc.pid) if "fin-sim" in Path(f"/proc/{c}/cmdline").read_bytes().decode(
            errors="replace")] if runner is not None else []
        for c in sims:
            rss = _rss_mib(c)
            if rss is not None:
                series["fin-sim"].append((now, rss))
        time.sleep(0.5)
    assert proc.wait(timeout=60) == 0, proc.stderr.read() if proc.stderr else ""
    wall = time.monotonic() - t0
    state = jn.read(tmp_path / "d")
    assert state.complete
    sim_s = sum(e.samples for e in state.gaits.values()) / 1000.0
    processes = {}
    for name, points in series.items():
        assert len(points) >= 10, f"{name}: too few RSS samples ({len(points)})"
        t = np.array([p[0] for p in points]) / wall * sim_s / 3600.0  # simulated hours
        rss = np.array([p[1] for p in points])
        steady = t >= t[-1] / 5
        slope = float(np.polyfit(t[steady], rss[steady], 1)[0])
        growth = float(rss[-1] - rss[steady][0])
        assert growth < MAX_GROWTH_MIB[name], f"{name}: RSS grew {growth:.1f} MiB over the soak"
        processes[name] = {"peak_mib": float(rss.max()), "slope_mib_per_h": slope, "growth_mib": growth}
    figures["soak"] = {"simulated_h": sim_s / 3600.0, "wall_s": wall, "gaits": len(state.gaits),
                       "processes": processes}
