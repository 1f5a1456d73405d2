"""Integrity end to end (issue 20): bit flips on disk are noticed, one writer per campaign, no orphan fin-sim.

- 1,000 single-bit flips each (100 in the ci profile) in a recording, gaits.parquet, histories.parquet and a model's
  weights: each refused with one line or read back identical (tests/analysis/bitflips.py);
- `resume` while a `run` is active: the second process is refused naming the holder, the campaign finishes intact;
- two `run`s started together into one directory: one campaign, the other refused in one line, no traceback;
- a `run` killed (SIGKILL) before its first byte to fin-sim: the fin-sim child (checked by PID) exits.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import torch
from conftest import PROFILE
from helpers import ROOT, finbench, write_campaign

from analysis.dataset import DatasetError, extract_all, read_table, write_dataset
from analysis.extract import Settings
from analysis.models.artifacts import ModelLoadError, load_model, save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from bench import journal as jn
from bench.integrity import campaign_problems
from domain.recording.reader import RecordingError
from tests.analysis.bitflips import flip_file, frames_same, recording_content, state_same
from tests.analysis.recording_factory import write_gait
from tests.analysis.synthetic_dataset import write_synthetic_dataset

FULL = PROFILE == "full"
FLIPS = 1000 if FULL else 100
RESUME_TRIALS = 20 if FULL else 3
RUN_PAIRS = 30 if FULL else 3
KILLS = 20 if FULL else 5


def _record(figures: dict[str, Any], key: str, value: Any) -> None:
    figures.setdefault("integrity", {})[key] = value


def test_bit_flips_are_detected_with_one_line_or_harmless(tmp_path: Path, figures: dict[str, Any]) -> None:
    torch.set_num_threads(1)
    gaits = tmp_path / "gaits"
    gaits.mkdir()
    for i, stroke in enumerate((20.0, 30.0, 40.0)):
        write_gait(gaits, gait_id=f"g{i:04d}_f1.500_s{stroke:.0f}_p20_o22.5_fwd", stroke=stroke, cycles=8, seed=i)
    paths = sorted(gaits.glob("*.mcap"))
    rows, _ = extract_all(paths, Settings(bins=20), workers=1)
    ds = tmp_path / "ds"
    write_dataset(ds, rows, paths, Settings(bins=20), "test")
    data = load_material(write_synthetic_dataset(tmp_path / "synthetic", material="pdms-1-10", seed=3, bins=20))
    model, report = train(data, "mlp", TrainSettings(seed=0, max_epochs=2, patience=2, cal_scheme="random"),
                          progress=False)
    card = save_model(model, data, report, tmp_path / "models")
    results = [
        flip_file(paths[0], recording_content, lambda a, b: a == b, RecordingError, FLIPS, 11, "recording (.mcap)"),
        flip_file(ds / "gaits.parquet", lambda p: read_table(ds, "gaits"), frames_same, DatasetError, FLIPS, 12,
                  "gaits.parquet"),
        flip_file(ds / "histories.parquet", lambda p: read_table(ds, "histories"), frames_same, DatasetError, FLIPS,
                  13, "histories.parquet"),
        flip_file(card.with_suffix(".pt"), lambda p: load_model(card)[0].state_dict(), state_same, ModelLoadError,
                  FLIPS, 14, "model weights (.pt)"),
    ]
    _record(figures, "flips", [r.row() for r in results])
    for r in results:
        assert r.flips == FLIPS and r.detected + r.identical == FLIPS, r.row()
        assert not r.tracebacks, r.tracebacks[:5]
        assert not r.silent, r.silent[:5]
        assert not r.multiline, r.multiline[:3]


def _campaign(tmp: Path, speed: str = "4", strokes: tuple[float, ...] = (15, 25)) -> Path:
    return write_campaign(tmp / "c.toml", f"sim://rigid?speed={speed}", cycles=4, strokes=strokes)


def _spawn(*args: str, cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "bench", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def _wait_for(path: Path, proc: subprocess.Popen[str], timeout: float = 30.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if path.exists():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    return False


def test_resume_while_run_is_active_is_refused(tmp_path: Path, figures: dict[str, Any]) -> None:
    refused = intact = 0
    for trial in range(RESUME_TRIALS):
        tmp = tmp_path / f"t{trial}"
        tmp.mkdir()
        campaign = _campaign(tmp, speed="1", strokes=(15, 25, 40))  # real time: the run outlasts the resume's start
        run = _spawn("run", str(campaign), "--out", "d", "--yes", cwd=tmp)
        assert _wait_for(tmp / "d" / jn.JOURNAL_NAME, run), run.communicate()
        second = finbench("resume", "d", "--yes", cwd=tmp)
        assert run.poll() is None, "the run ended before the resume started: lengthen the campaign"
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0, err[-2000:]
        assert second.returncode != 0 and "Traceback" not in second.stderr, second.stderr[-2000:]
        assert f"PID {run.pid} on" in second.stderr and len(second.stderr.strip().splitlines()) <= 3, second.stderr
        refused += 1
        state = jn.read(tmp / "d")
        assert state.complete and not campaign_problems(tmp / "d")
        again = finbench("resume", "d", "--yes", cwd=tmp)  # the campaign is intact: a later resume agrees
        assert again.returncode == 0 and "campaign complete" in again.stdout, again.stderr[-2000:]
        assert not (tmp / "d" / ".finbench.lock").exists()
        intact += 1
    _record(figures, "resume_while_run", {"trials": RESUME_TRIALS, "refused": refused, "intact": intact})


def test_two_simultaneous_runs_no_traceback(tmp_path: Path, figures: dict[str, Any]) -> None:
    tracebacks = one_campaign = 0
    for pair in range(RUN_PAIRS):
        tmp = tmp_path / f"p{pair}"
        tmp.mkdir()
        campaign = _campaign(tmp, speed="max", strokes=(15,))
        procs = [_spawn("run", str(campaign), "--out", "d", "--yes", cwd=tmp) for _ in range(2)]
        outputs = [p.communicate(timeout=300) for p in procs]
        results = [(p.returncode, out, err) for p, (out, err) in zip(procs, outputs, strict=True)]
        tracebacks += sum("Traceback" in err for _, _, err in results)
        codes = sorted(rc for rc, _, _ in results)
        assert codes[0] == 0 and codes[1] != 0, results
        loser = next(err for rc, _, err in results if rc != 0)
        assert "another finbench is writing" in loser or "already holds a campaign" in loser, loser
        assert jn.read(tmp / "d").complete and not campaign_problems(tmp / "d")
        assert not list((tmp / "d").glob(".*.tmp")) and not list((tmp / "d").glob(".*.partial"))
        one_campaign += 1
    _record(figures, "two_runs", {"pairs": RUN_PAIRS, "tracebacks": tracebacks, "one_campaign": one_campaign})
    assert tracebacks == 0


def _fin_sim_children(pid: int) -> list[int]:
    out = []
    for p in Path("/proc").iterdir():
        if not p.name.isdigit():
            continue
        try:
            ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            if ppid == pid and b"fin-sim" in (p / "cmdline").read_bytes():
                out.append(int(p.name))
        except (OSError, ValueError, IndexError):
            continue
    return out


def _running(pid: int) -> bool:
    """Alive and not a zombie (a container's init may leave an exited orphan unreaped)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


def _orphans_after_kill(sims: list[int]) -> list[int]:
    """The fin-sim PIDs still running 5 s after their parent was killed; each is then killed (ours, by PID: none is
    left for the next trial)."""
    deadline = time.monotonic() + 5
    while any(_running(p) for p in sims) and time.monotonic() < deadline:
        time.sleep(0.05)
    left = [p for p in sims if _running(p)]
    for p in left:
        os.kill(p, signal.SIGKILL)
    return left


def test_kill_before_hello_leaves_no_fin_sim(tmp_path: Path, figures: dict[str, Any]) -> None:
    if not (ROOT / "firmware" / "build" / "fin-sim").exists():
        pytest.fail("fin-sim is not built: `make -C firmware host`")
    campaign = _campaign(tmp_path, speed="1")
    orphans, killed = [], 0
    for trial in range(KILLS):
        run = _spawn("run", str(campaign), "--out", f"d{trial}", "--yes", cwd=tmp_path)
        sims: list[int] = []
        t0 = time.monotonic()
        while not sims and time.monotonic() - t0 < 20 and run.poll() is None:
            sims = _fin_sim_children(run.pid)
            time.sleep(0.002)
        run.send_signal(signal.SIGKILL)
        run.communicate()
        assert sims, "fin-sim was never started"
        killed += 1
        orphans += _orphans_after_kill(sims)
    _record(figures, "kill_before_hello", {"kills": killed, "orphans": len(orphans)})
    assert not orphans, f"fin-sim still running after its parent was killed: PIDs {orphans}"


def test_kill_mid_run_leaves_no_fin_sim(tmp_path: Path, figures: dict[str, Any]) -> None:
    """After HELLO the host's pty close reaches fin-sim as EIO: no orphan either (a kill once the journal exists)."""
    campaign = _campaign(tmp_path, speed="1")
    orphans, killed = [], 0
    for trial in range(KILLS // 2):
        run = _spawn("run", str(campaign), "--out", f"d{trial}", "--yes", cwd=tmp_path)
        assert _wait_for(tmp_path / f"d{trial}" / jn.JOURNAL_NAME, run), run.communicate()
        time.sleep(0.3 + 0.2 * trial % 1.5)
        sims = _fin_sim_children(run.pid)
        run.send_signal(signal.SIGKILL)
        run.communicate()
        assert sims, "no fin-sim child while the run was active"
        killed += 1
        orphans += _orphans_after_kill(sims)
    _record(figures, "kill_mid_run", {"kills": killed, "orphans": len(orphans)})
    assert not orphans, f"fin-sim still running after its parent was killed mid-run: PIDs {orphans}"
