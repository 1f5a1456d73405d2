"""The runner against the real simulated bench (fin-sim on a pty): a small campaign, kill -9 and resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench import journal as jn
from domain.recording.reader import read_recording
from domain.recording.writer import sha256_of

pytestmark = pytest.mark.usefixtures("fin_sim")

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-t"
operator = "pytest"
device = "sim://pdms-1-10?seed=3&speed=max"
[sampling]
block_samples = 20
[gait]
cycles = {cycles}
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [1.5, 2.0]
stroke_amplitude_deg = [15, 25, 40]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def finbench(*args: str, cwd: Path, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, **kw)  # type: ignore[call-overload]


def _campaign(tmp_path: Path, cycles: int = 4) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN.format(cycles=cycles))
    return path


def _check_dir(out: Path, total: int) -> jn.JournalState:
    state = jn.read(out)
    assert len(state.by_state()["done"]) == total and state.complete
    files = sorted(out.glob("*.mcap"))
    assert len(files) == total
    assert not list(out.glob(".*.partial"))
    for entry in state.gaits.values():
        rec = read_recording(out / entry.file, wire=True, validate=True)
        assert rec.metadata["gait_id"] == entry.gait_id
        assert len(rec.sample_rows()) > 1000 and rec.message_counts["/fin/samples"] > 50
        assert rec.attachments["campaign.toml"].startswith(b"\n[campaign]")
        assert json.loads(rec.metadata["calibration"])["source"] == "nominal"
        assert rec.metadata["firmware_build_id"].startswith("fin-sim")
        cycles = set(rec.sample_rows()["cycle"].tolist())
        assert {1, 2, 3, 4} <= cycles
        link = rec.messages["/fin/link"][-1]  # lockstep: nothing lost, nothing dropped, at the default threshold
        assert entry.samples_lost == 0 and link.samples_lost == 0 and link.samples_dropped_device == 0
        assert link.samples_received == link.samples_expected == len(rec.sample_rows())
        assert link.crc == 0 and link.sequence_gap == 0
        assert np.all(np.diff(rec.index) == 1)
    return state


def test_small_campaign_completes(tmp_path: Path) -> None:
    r = finbench("run", str(_campaign(tmp_path)), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "campaign complete: 6 done" in r.stdout
    _check_dir(tmp_path / "d", 6)
    s = finbench("status", "d", cwd=tmp_path)
    assert s.returncode == 0 and "done: 6" in s.stdout and "all gaits done" in s.stdout


def test_same_seed_same_samples_and_no_loss_at_max_speed(tmp_path: Path) -> None:
    campaign = _campaign(tmp_path)  # 10 s rests: over a minute of device time, so waits count from each gait's start
    campaign.write_text(campaign.read_text().replace("rest_s = 0.2", "rest_s = 10"))
    for out in ("a", "b"):
        r = finbench("run", str(campaign), "--out", out, "--yes", cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    first, second = _check_dir(tmp_path / "a", 6), _check_dir(tmp_path / "b", 6)
    for gait_id, entry in first.gaits.items():
        a = read_recording(tmp_path / "a" / entry.file, validate=True)
        b = read_recording(tmp_path / "b" / second.gaits[gait_id].file, validate=True)
        assert np.array_equal(a.index, b.index)
        assert np.array_equal(a.sample_rows(), b.sample_rows())  # every decoded field of every sample
        assert entry.attempts == 1 and second.gaits[gait_id].attempts == 1  # no retry, no reconnect
        events = [[(e.kind, e.sample_index) for e in r.messages["/fin/events"]] for r in (a, b)]
        assert events[0] == events[1] and len(events[0]) > 4


def _kill_when(proc: subprocess.Popen[str], out: Path, running_index: int, timeout: float = 120) -> None:
    """SIGKILL the runner's process group once the journal shows gait `running_index` running."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = jn.read(out)
        except jn.JournalError:
            state = None
        if state is not None:
            entry = next((e for e in state.gaits.values() if e.index == running_index), None)
            if entry is not None and entry.state in ("running", "done"):
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                return
        if proc.poll() is not None:
            pytest.fail(f"runner exited before gait {running_index} started: {proc.stderr.read()}")  # type: ignore
        time.sleep(0.002)
    pytest.fail("timed out waiting for the runner")


@pytest.mark.parametrize("kill_at", [0, 2, 4])
def test_kill_9_then_resume_completes_without_losing_files(tmp_path: Path, kill_at: int) -> None:
    campaign = _campaign(tmp_path, cycles=6)
    out = tmp_path / "d"
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(campaign), "--out", "d", "--yes"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    _kill_when(proc, out, kill_at)
    assert proc.returncode == -signal.SIGKILL
    before = jn.read(out)
    done_before = {e.gait_id: e.sha256 for e in before.gaits.values() if e.state == "done"}
    interrupted = [e.gait_id for e in before.gaits.values() if e.state == "running"]
    assert len(done_before) >= kill_at
    r = finbench("resume", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    after = _check_dir(out, 6)
    for gait_id, sha in done_before.items():  # no finished file lost or altered
        assert after.gaits[gait_id].sha256 == sha
        assert sha256_of(out / after.gaits[gait_id].file) == sha
    for gait_id in interrupted:  # the interrupted gait was re-run (or adopted if it had just finished)
        e = after.gaits[gait_id]
        assert e.attempts >= 2 or e.reason.startswith("adopted")
    assert any(s["event"] == "resume" for s in after.sessions)


def test_resume_refuses_a_changed_campaign_file(tmp_path: Path) -> None:
    campaign = _campaign(tmp_path)
    r = finbench("run", str(campaign), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    journal_before = (tmp_path / "d" / jn.JOURNAL_NAME).read_bytes()
    changed = tmp_path / "changed.toml"
    changed.write_text(campaign.read_text().replace("rest_s = 0.2", "rest_s = 0.3"))
    r = finbench("resume", "d", "--campaign", str(changed), "--yes", cwd=tmp_path)
    assert r.returncode != 0 and "differs from the campaign file" in r.stderr
    r = finbench("resume", "d", "--device", "sim://pdms-1-10?seed=4", "--yes", cwd=tmp_path)
    assert r.returncode != 0 and "differs from the journal" in r.stderr
    assert (tmp_path / "d" / jn.JOURNAL_NAME).read_bytes() == journal_before


def test_run_refuses_material_mismatch_and_an_existing_campaign(tmp_path: Path) -> None:
    campaign = _campaign(tmp_path)
    r = finbench("run", str(campaign), "--out", "d", "--device", "sim://rigid", "--yes", cwd=tmp_path)
    assert r.returncode != 0 and "simulates rigid" in r.stderr
    assert not (tmp_path / "d").exists()
    assert finbench("run", str(campaign), "--out", "d", "--yes", cwd=tmp_path).returncode == 0
    r = finbench("run", str(campaign), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode != 0 and "finbench resume" in r.stderr
