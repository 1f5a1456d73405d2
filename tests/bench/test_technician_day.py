"""A technician's day on the (simulated) tank, through the real `finbench` commands (issue 18).

- The day: a campaign with a relative calibration runs from the lab folder against a `finbench sim` port; it is
  killed (kill -9); the device comes back on another pty with the same identity (a USB replug); a device of another
  identity is refused with the fix; the campaign resumes from another working directory to the end.
- A faulty link (ber 1e-5) halts after 3 failed gaits, with one line and the tank time wasted, and resumes.
- A calibration of another board is refused; --accept-calibration uses it and records the override.
- policy = "skip" runs none of the skipped gaits; journal and status agree.
- `finbench sim` serves one client session after another, each from a fresh device, until Ctrl-C.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench import calibration as cal
from bench import campaign as cp
from bench import journal as jn
from bench.estimate import estimate
from bench.session import Session
from domain.recording.reader import read_recording
from domain.recording.writer import sha256_of
from protocol.messages import Estop, State

pytestmark = pytest.mark.usefixtures("fin_sim")

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-day"
operator = "technician"
device = "sim://pdms-1-10?seed=1&speed=max"
[gait]
cycles = 3
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [1.5, 2.0]
stroke_amplitude_deg = [15, 25, 40]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""
BER_URL = "sim://pdms-1-10?seed=1&speed=max&ber=0.00001&grace_ms=200"


def finbench(*args: str, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, stdin=subprocess.DEVNULL, env=_env())


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def no_traceback(r: subprocess.CompletedProcess[str]) -> None:
    assert "Traceback" not in r.stderr and "Traceback" not in r.stdout, r.stderr


class SimPort:
    """`finbench sim` in the background: its pty path in `port`; stop() sends Ctrl-C and returns its stderr."""

    def __init__(self, material: str, speed: str = "max", seed: int = 1) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "bench", "sim", "-m", material, "--seed", str(seed),
                                      "--speed", speed], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                     text=True, env=_env())
        assert self.proc.stdout is not None
        self.port = self.proc.stdout.readline().strip()
        assert self.port.startswith("/dev/"), self.proc.stderr.read() if self.proc.stderr else ""
        self.stderr = ""

    def stop(self) -> str:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            _, self.stderr = self.proc.communicate(timeout=30)
        return self.stderr

    def __enter__(self) -> SimPort:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()


def _lab(tmp_path: Path, board: str = "sim-pdms-1-10", extra: str = "") -> tuple[Path, Path]:
    """lab/campaigns/day.toml naming ../calibrations/<file> (relative to the campaign file), and that file."""
    lab = tmp_path / "lab"
    (lab / "campaigns").mkdir(parents=True)
    now = dt.datetime.now(dt.UTC)
    calibration = dataclasses.replace(cal.nominal(), device_id=board, created=now.isoformat(),
                                      notes={"fixture": "simulated"})
    path = cal.save(calibration, lab / "calibrations", now)
    relative = f'[calibration]\nfile = "../calibrations/{path.name}"\n'
    (lab / "campaigns" / "day.toml").write_text(CAMPAIGN + extra + relative)
    return lab, path


def _wait_done(out: Path, n: int, timeout: float = 120.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            done = len(jn.read(out).by_state()["done"])
        except jn.JournalError:
            done = 0
        if done >= n:
            return done
        time.sleep(0.02)
    raise AssertionError(f"{out}: fewer than {n} gaits done within {timeout:g} s")


def test_a_technicians_day(tmp_path: Path) -> None:
    lab, cal_path = _lab(tmp_path)
    out = lab / "runs" / "day"
    first = SimPort("pdms-1-10", speed="10")  # paced, so the kill lands inside the campaign
    try:
        # 1. the campaign runs from the lab folder, against the controller's port
        run = subprocess.Popen([sys.executable, "-m", "bench", "run", "campaigns/day.toml", "--out", "runs/day",
                                "--device", first.port, "--yes"], cwd=lab, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, stdin=subprocess.DEVNULL, env=_env())
        _wait_done(out, 2)
        # 2. it is killed
        run.send_signal(signal.SIGKILL)
        run.communicate(timeout=30)
        killed = jn.read(out)
        assert not killed.complete and 2 <= len(killed.by_state()["done"]) < 6
        assert killed.header["device_id"] == "sim-pdms-1-10" and killed.header["calibration_copy"] == "calibration.json"
        assert (out / "calibration.json").read_bytes() == cal_path.read_bytes()
        assert killed.header["calibration_sha256"] == sha256_of(cal_path)
        # 3. the device comes back under another pty with the same identity (the USB replug)
        with SimPort("pdms-1-10") as second:
            assert second.port != first.port
            first.stop()
            runs = lab / "runs"
            # a device of another identity on a third port is refused with the fix; nothing written
            journal_before = (out / jn.JOURNAL_NAME).read_bytes()
            with SimPort("rigid") as other:
                refused = finbench("resume", "day", "--device", other.port, "--yes", cwd=runs)
            assert refused.returncode == 1, refused.stderr
            no_traceback(refused)
            lines = [ln for ln in refused.stderr.splitlines() if ln.strip()]
            assert len(lines) == 1 and "is sim-rigid (firmware" in lines[0], refused.stderr
            assert "but this campaign ran on sim-pdms-1-10" in lines[0] and "finbench ports" in lines[0]
            assert (out / jn.JOURNAL_NAME).read_bytes() == journal_before
            # 4. it resumes from another working directory (the relative calibration is the campaign's copy)
            cal_path.rename(cal_path.with_suffix(".moved"))  # the original moved away: the copy is what is used
            resumed = finbench("resume", "day", "--device", second.port, "--yes", cwd=runs)
            assert resumed.returncode == 0, resumed.stderr
            assert "campaign complete: 6 done" in resumed.stdout
            assert f"device {first.port} -> {second.port}: accepted (same device identity)" in resumed.stderr
    finally:
        first.stop()
    state = jn.read(out)
    assert state.complete and len(state.by_state()["done"]) == 6
    moved = [s for s in state.sessions if s["event"] == "device"]
    assert len(moved) == 1 and moved[0]["previous"] == first.port and moved[0]["device"] == second.port
    assert moved[0]["device_id"] == "sim-pdms-1-10" and moved[0]["reason"] == "same device identity"
    starts = [s for s in state.sessions if s["event"] == "start"]
    assert [s["device"] for s in starts] == [first.port, second.port]
    assert {s["device_id"] for s in starts} == {"sim-pdms-1-10"}
    for entry in state.gaits.values():
        rec = read_recording(out / entry.file, validate=True)
        calibration = json.loads(rec.metadata["calibration"])
        assert calibration["source"] == str(cal_path.resolve()) and calibration["device_id"] == "sim-pdms-1-10"
        assert rec.metadata["device_id"] == "sim-pdms-1-10"
    status = finbench("status", "runs/day", cwd=lab)
    assert status.returncode == 0 and f"device changed: {first.port} -> {second.port}" in status.stdout
    assert "all gaits done" in status.stdout
    log = (out / "finbench.log").read_text()
    assert log.count("finbench.campaign: run ") == 1 and "finbench.campaign: resume " in log
    assert "campaign complete: 6 done" in log
    # `campaign check`'s estimate against this campaign's journal (device time: samples / rate of each done gait;
    # fin-sim behind the ptys ran in lockstep, as the campaign's own sim:// device does)
    c = cp.load(out / "campaign.toml")
    recorded = sum(e.samples + e.samples_lost for e in state.gaits.values()) / c.sample_rate_hz
    error = estimate(c, cp.plan(c)).device_s / recorded - 1
    print(f"tank-time estimate against the journal: {100 * error:+.2f} % ({recorded:.2f} s recorded)")
    assert abs(error) < 0.05


def test_a_faulty_link_halts_after_three_failed_gaits_and_resumes(tmp_path: Path) -> None:
    lab, _ = _lab(tmp_path)
    r = finbench("run", "campaigns/day.toml", "--out", "runs/ber", "--device", BER_URL, "--yes", cwd=lab)
    assert r.returncode == 2, r.stderr
    no_traceback(r)
    halted = [ln for ln in r.stderr.splitlines() if "campaign halted" in ln]
    assert len(halted) == 1, r.stderr
    line = halted[0]
    assert "campaign halted by the stop guard: 3 gaits failed in a row" in line
    assert "the link corrupts frames" in line and "check the USB cable" in line
    assert "of tank time in 9 attempts produced nothing kept" in line and "`finbench resume runs/ber`" in line
    state = jn.read(lab / "runs" / "ber")
    groups = state.by_state()
    assert len(groups["failed"]) == 3 and len(groups["pending"]) == 3 and not groups["done"]
    assert all(e.attempts == 3 for e in groups["failed"]) and all(e.attempts == 0 for e in groups["pending"])
    halt = state.sessions[-1]
    assert halt["event"] == "halted" and halt["guard"] == "max_consecutive_failed_gaits" and halt["attempts"] == 9
    assert halt["wasted_s"] > 10 and f"{halt['wasted_s']:.1f} s of tank time" in line
    assert len(list((lab / "runs" / "ber" / "failed").glob("*.mcap"))) == 9  # every attempt kept as evidence
    status = finbench("status", "runs/ber", cwd=lab)
    assert "failed: 3" in status.stdout and "halted by the stop guard (max_consecutive_failed_gaits)" in status.stdout
    assert "produced nothing kept; `finbench resume runs/ber` continues" in status.stdout
    # the link repaired: the fault options change no data, so the same device without them resumes it
    fixed = finbench("resume", "runs/ber", "--device", "sim://pdms-1-10?seed=1&speed=max", "--yes", cwd=lab)
    assert fixed.returncode == 0 and "campaign complete: 6 done" in fixed.stdout, fixed.stderr
    assert "accepted (options that change no data: ber, grace_ms)" in fixed.stderr
    # a data option (the simulated board's seed) is another device
    other = finbench("resume", "runs/ber", "--device", "sim://pdms-1-10?seed=2&speed=max", "--yes", cwd=lab)
    assert other.returncode == 1 and "differs from the journal's" in other.stderr and "in seed" in other.stderr


def test_a_calibration_of_another_board_is_refused_and_the_override_recorded(tmp_path: Path) -> None:
    lab, cal_path = _lab(tmp_path, board="sim-rigid")
    r = finbench("run", "campaigns/day.toml", "--out", "runs/x", "--yes", cwd=lab)
    assert r.returncode == 1
    no_traceback(r)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "was fitted on board sim-rigid, but the device is sim-pdms-1-10" in lines[0]
    assert "finbench calibrate --device URL" in lines[0] and "--accept-calibration" in lines[0]
    assert not (lab / "runs").exists()  # refused before anything was written
    check = finbench("campaign", "check", "campaigns/day.toml", "--device", "sim://pdms-1-10?seed=1", cwd=lab)
    assert check.returncode == 1 and "fitted on board sim-rigid" in check.stderr
    check = finbench("campaign", "check", "campaigns/day.toml", "--device", "sim://pdms-1-10?seed=1",
                     "--accept-calibration", cwd=lab)
    assert check.returncode == 0 and "warning:" in check.stderr and "fitted on board sim-rigid" in check.stderr
    ok = finbench("run", "campaigns/day.toml", "--out", "runs/x", "--yes", "--accept-calibration", cwd=lab)
    assert ok.returncode == 0 and "campaign complete: 6 done" in ok.stdout, ok.stderr
    state = jn.read(lab / "runs" / "x")
    override = state.header["calibration_override"]
    assert "fitted on board sim-rigid, but the device is sim-pdms-1-10" in override
    assert "--accept-calibration" in override
    for entry in state.gaits.values():
        assert read_recording(lab / "runs" / "x" / entry.file).metadata["calibration_override"] == override
    assert f"override: {override}" in finbench("status", "runs/x", cwd=lab).stdout
    assert override in (lab / "runs" / "x" / "finbench.log").read_text()


def test_campaign_check_validates_the_calibration_as_run_does(tmp_path: Path) -> None:
    lab, cal_path = _lab(tmp_path)
    ok = finbench("campaign", "check", "lab/campaigns/day.toml", "--device", "sim://pdms-1-10?seed=1", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr  # relative to the campaign file, from any working directory
    assert "sim-pdms-1-10, firmware fin-sim" in ok.stdout and "the calibration's board" in ok.stdout
    assert "estimated tank time" in ok.stdout
    campaign = lab / "campaigns" / "day.toml"
    text = campaign.read_text()
    campaign.write_text(text.replace(cal_path.name, "missing.json"))
    r = finbench("campaign", "check", "campaigns/day.toml", cwd=lab)
    assert r.returncode == 1 and "no such calibration file" in r.stderr and "relative to the campaign file" in r.stderr
    assert len([ln for ln in r.stderr.splitlines() if ln.strip()]) == 1
    run = finbench("run", "campaigns/day.toml", "--out", "runs/m", "--yes", cwd=lab)
    assert run.returncode == 1 and "no such calibration file" in run.stderr  # check and run agree
    old = dt.datetime.now(dt.UTC) - dt.timedelta(days=40)
    stale = cal.save(dataclasses.replace(cal.load(cal_path), created=old.isoformat()), lab / "calibrations", old)
    campaign.write_text(text.replace(cal_path.name, stale.name) + "")
    warn = finbench("campaign", "check", "campaigns/day.toml", cwd=lab)
    assert warn.returncode == 0 and "days old (limit 30)" in warn.stderr
    campaign.write_text(text.replace(cal_path.name, stale.name).replace('[calibration]\n',
                                                                        '[calibration]\non_stale = "refuse"\n'))
    refuse = finbench("campaign", "check", "campaigns/day.toml", cwd=lab)
    assert refuse.returncode == 1 and "days old (limit 30)" in refuse.stderr
    no_traceback(refuse)


def test_policy_skip_runs_none_of_the_skipped_gaits(tmp_path: Path) -> None:
    text = CAMPAIGN.replace("stroke_amplitude_deg = [15, 25, 40]", "stroke_amplitude_deg = [15, 40]") + \
        '[attainable]\npolicy = "skip"\n'  # 40 deg at 2 Hz is outside Eq. 1 (stroke < 97 - 30 f = 37)
    (tmp_path / "c.toml").write_text(text)
    skipped = [s.gait_id for s in cp.plan(cp.parse(text)) if s.action == "skip"]
    assert skipped == ["g0003_f2.000_s40_p15_o0_fwd"]
    r = finbench("run", "c.toml", "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0 and "campaign complete: 3 done, 1 skipped" in r.stdout, r.stderr
    assert not (tmp_path / "d" / f"{skipped[0]}.mcap").exists() and not (tmp_path / "d" / "failed").exists()
    records = [json.loads(ln) for ln in (tmp_path / "d" / jn.JOURNAL_NAME).read_text().splitlines()]
    assert [r["state"] for r in records if r.get("gait_id") == skipped[0]] == ["skipped"]  # never running
    state = jn.read(tmp_path / "d")
    assert state.gaits[skipped[0]].attempts == 0
    status = finbench("status", "d", cwd=tmp_path).stdout
    counts = dict(part.split(": ") for part in status.splitlines()[1].split("  "))
    assert {k: int(v) for k, v in counts.items() if k != "total"} == {k: len(v) for k, v in state.by_state().items()}
    assert "all gaits done (1 skipped by the attainable-region policy)" in status


def test_finbench_sim_serves_sessions_until_ctrl_c_each_from_a_fresh_device() -> None:
    sim = SimPort("rigid")
    try:
        with Session.open(sim.port) as first:
            assert first.info is not None and first.info.device_id == "sim-rigid"
            first.command(Estop())
            assert first.status().state == State.ESTOP
        for _ in range(2):  # closed and reopened at once: still a fresh device, never the latched one
            with Session.open(sim.port) as again:
                assert again.status_at_connect is not None and again.status_at_connect.state == State.IDLE
        assert sim.proc.poll() is None  # still serving after its clients left
    finally:
        err = sim.stop()
    assert sim.proc.returncode == 0 and "stopped after 3 client session(s)" in err
    assert "Ctrl-C stops it" in err and "each from a fresh device" in err
