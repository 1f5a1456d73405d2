"""kill -9 of `finbench run` (and of `finbench resume`) at seeded random moments; resume loses nothing done."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import check_recording, done_checksums, finbench, write_campaign

from bench import journal as jn

pytestmark = pytest.mark.usefixtures("fin_sim")
TRIALS = 20
GAITS = 4
# paced at 4x real time so a seeded kill moment (up to 0.6 s after a gait starts) lands inside the run on a fast,
# quiet machine too (at speed=max a 4-gait campaign can finish before it)
DEVICE = "sim://rigid?seed=11&speed=4"


def _start(args: list[str], cwd: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-m", "bench", *args], cwd=cwd, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)


def _kill_at(proc: subprocess.Popen[bytes], out: Path, gait: int, extra_s: float, timeout: float = 120) -> bool:
    """SIGKILLs the process group `extra_s` after the journal shows gait index `gait` running (or done).
    Returns False when the process had already exited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            state = jn.read(out)
        except (jn.JournalError, OSError):
            state = None
        if state is not None and any(e.index >= gait and e.state in ("running", "done")
                                     for e in state.gaits.values()):
            break
        time.sleep(0.002)
    time.sleep(extra_s)
    if proc.poll() is not None:
        return False
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    return True


def test_kill_9_at_random_moments_then_resume(tmp_path_factory: pytest.TempPathFactory,
                                              figures: dict[str, Any]) -> None:
    rng = np.random.default_rng(20261213)
    survived, checked, rerun, killed = 0, 0, 0, 0
    for trial in range(TRIALS):
        tmp = tmp_path_factory.mktemp(f"kill{trial}")
        out = tmp / "d"
        campaign = write_campaign(tmp / "c.toml", DEVICE, cycles=4, strokes=(10, 20, 30, 40)[:GAITS])
        proc = _start(["run", str(campaign), "--out", "d", "--yes"], tmp)
        killed += _kill_at(proc, out, int(rng.integers(0, GAITS)), float(rng.uniform(0.0, 0.6)))
        if (out / jn.JOURNAL_NAME).exists() and rng.random() < 0.3:  # sometimes kill the resume as well
            before = done_checksums(out)
            proc = _start(["resume", "d", "--yes"], tmp)
            killed += _kill_at(proc, out, 0, float(rng.uniform(0.0, 0.8)))
            after = done_checksums(out)
            assert {g: after.get(g) for g in before} == before, f"trial {trial}: a killed resume lost a done gait"
        if not (out / jn.JOURNAL_NAME).exists():  # killed before the journal's first line: run again from scratch
            r = finbench("run", str(campaign), "--out", "d", "--yes", cwd=tmp)
            assert r.returncode == 0, r.stderr
            survived += 1
            continue
        before = done_checksums(out)
        interrupted = {e.gait_id for e in jn.read(out).gaits.values() if e.state == "running"}
        r = finbench("resume", "d", "--yes", cwd=tmp)
        assert r.returncode == 0, f"trial {trial}: {r.stderr[-2000:]}"
        state = jn.read(out)
        assert state.complete and len(state.by_state()["done"]) == GAITS
        after = done_checksums(out)
        assert {g: after[g] for g in before} == before, f"trial {trial}: a done gait changed or vanished"
        assert not list(out.glob(".*.partial")) and len(list(out.glob("*.mcap"))) == GAITS
        for e in state.gaits.values():
            check_recording(out / e.file, 0.001)
        checked += len(before)
        rerun += len(interrupted)
        survived += 1
    assert survived == TRIALS and killed >= TRIALS // 2
    figures["kill"] = {"trials": TRIALS, "survived": survived, "done_checked": checked, "rerun": rerun,
                       "kills": killed}
