"""Ctrl-C and SIGTERM during `finbench run` on a terminal: the question, both answers, a second Ctrl-C, SIGTERM."""

from __future__ import annotations

import os
import pty
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench import journal as jn
from domain.recording.reader import read_recording

pytestmark = pytest.mark.usefixtures("fin_sim")

CAMPAIGN = """
[campaign]
material = "rigid"
fin_id = "fin-t"
operator = "pytest"
device = "sim://rigid?seed=4&speed=2"
[sampling]
block_samples = 20
[gait]
cycles = 10
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [1.5, 2.0]
stroke_amplitude_deg = [15, 25, 40]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""
QUESTION = "[f]inish the current gait then stop, or [s]top now"


class Run:
    """`finbench run` with its stdin on a pseudo-terminal (so it is interactive) and stderr collected."""

    def __init__(self, tmp_path: Path) -> None:
        (tmp_path / "c.toml").write_text(CAMPAIGN)
        self.out = tmp_path / "d"
        self.master, slave = pty.openpty()
        self.proc = subprocess.Popen([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--yes"],
                                     cwd=tmp_path, stdin=slave, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     start_new_session=True)
        os.close(slave)
        self.stderr = b""

    def wait_running(self, index: int, timeout: float = 60) -> None:
        """Until the journal shows gait `index` running."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            try:
                entry = next((e for e in jn.read(self.out).gaits.values() if e.index == index), None)
            except jn.JournalError:
                entry = None
            if entry is not None and entry.state == "running":
                time.sleep(0.2)  # well inside the gait (~3.5 s of wall time at speed 2)
                return
            assert self.proc.poll() is None, self.proc.stderr.read()  # type: ignore[union-attr]
            time.sleep(0.005)
        pytest.fail(f"gait {index} never ran")

    def read_until(self, text: str, timeout: float = 20) -> None:
        """Collect stderr until `text` appears."""
        fd = self.proc.stderr.fileno()  # type: ignore[union-attr]
        deadline = time.monotonic() + timeout
        while text.encode() not in self.stderr and time.monotonic() < deadline:
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                self.stderr += os.read(fd, 65536)
        assert text.encode() in self.stderr, self.stderr.decode(errors="replace")[-2000:]

    def signal(self, sig: int) -> None:
        os.kill(self.proc.pid, sig)

    def answer(self, line: str) -> None:
        os.write(self.master, line.encode() + b"\n")

    def finish(self, timeout: float = 60) -> jn.JournalState:
        self.proc.wait(timeout)
        self.stderr += self.proc.stderr.read()  # type: ignore[union-attr]
        os.close(self.master)
        return jn.read(self.out)


def _by_index(state: jn.JournalState) -> list[jn.GaitEntry]:
    return sorted(state.gaits.values(), key=lambda e: e.index)


def _ctrl_c_answered(tmp_path: Path, answer: str) -> tuple[Run, jn.JournalState]:
    """Ctrl-C during gait 1, the question answered; the runner must exit 3 (stopped by the operator)."""
    run = Run(tmp_path)
    run.wait_running(1)
    run.signal(signal.SIGINT)
    run.read_until(QUESTION)
    run.answer(answer)
    state = run.finish()
    assert run.proc.returncode == 3, run.stderr.decode()[-2000:]
    return run, state


def test_ctrl_c_then_finish_completes_the_gait_and_stops(tmp_path: Path) -> None:
    run, state = _ctrl_c_answered(tmp_path, "f")
    gaits = _by_index(state)
    assert [e.state for e in gaits[:2]] == ["done", "done"]  # the interrupted gait ran to its end
    assert all(e.state == "pending" for e in gaits[2:])
    rec = read_recording(run.out / gaits[1].file, wire=True, validate=True)
    assert set(range(1, 11)) <= set(rec.sample_rows()["cycle"].tolist())  # all its cycles are in its file
    assert state.sessions[-1]["event"] == "stopped" and "finish" in state.sessions[-1]["reason"]
    assert not list(run.out.glob(".*.partial"))


def test_ctrl_c_then_stop_now_leaves_the_gait_pending_for_resume(tmp_path: Path) -> None:
    run, state = _ctrl_c_answered(tmp_path, "s")
    gaits = _by_index(state)
    assert gaits[0].state == "done" and gaits[1].state == "pending"
    assert "interrupted by the operator" in gaits[1].reason
    assert sorted(p.name for p in run.out.glob("*.mcap")) == [gaits[0].file]  # no file of the dropped gait
    assert not list(run.out.glob(".*.partial"))
    assert state.sessions[-1]["event"] == "stopped" and "stop now" in state.sessions[-1]["reason"]


def test_a_second_ctrl_c_stops_without_waiting_for_the_answer(tmp_path: Path) -> None:
    run = Run(tmp_path)
    run.wait_running(1)
    run.signal(signal.SIGINT)
    run.read_until(QUESTION)
    run.signal(signal.SIGINT)
    state = run.finish()
    assert run.proc.returncode == 3, run.stderr.decode()[-2000:]
    assert _by_index(state)[1].state == "pending"
    assert not list(run.out.glob(".*.partial"))


def test_sigterm_stops_now(tmp_path: Path) -> None:
    run = Run(tmp_path)
    run.wait_running(1)
    run.signal(signal.SIGTERM)
    state = run.finish()
    assert run.proc.returncode == 3, run.stderr.decode()[-2000:]
    assert QUESTION.encode() not in run.stderr
    assert _by_index(state)[1].state == "pending"
    assert not list(run.out.glob(".*.partial"))
