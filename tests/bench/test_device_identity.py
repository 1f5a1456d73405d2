"""Resume by device identity (parsed URL, options that change no data, INFO device_id and firmware build) and the
stop guard's link-dead detector (issue 18)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

from bench import journal as jn
from bench.campaign_dir import SetupError, compare_urls, current_device, identity_mismatch, journal_identity
from bench.transport import DeviceUrl, device_key, neutral_options

P = DeviceUrl.parse


def test_options_that_change_no_data_are_left_out_of_the_device_key() -> None:
    assert device_key("sim://pdms-1-10?seed=1&speed=max") == device_key("sim://pdms-1-10?speed=4&seed=1")
    assert device_key("sim://pdms-1-10?seed=1&ber=1e-5&grace_ms=200") == device_key("sim://pdms-1-10?seed=1")
    assert device_key("sim://pdms-1-10?seed=1") != device_key("sim://pdms-1-10?seed=2")
    assert device_key("replay://rec?speed=max") == device_key("replay://rec?speed=2")
    assert device_key("can://virtual/x?node=1&bitrate=500000") == device_key("can://virtual/x?node=1")
    assert device_key("can://virtual/x?node=1") != device_key("can://virtual/x?node=2")
    assert neutral_options("/dev/ttyACM0") == frozenset()
    assert {"speed", "ber", "drop", "grace_ms"} <= neutral_options("sim://rigid") and "seed" not in neutral_options(
        "sim://rigid")


def test_compare_urls() -> None:
    j = P("sim://pdms-1-10?seed=1&speed=max")
    assert compare_urls(j, P("sim://pdms-1-10?speed=max&seed=1")) == "same"
    assert compare_urls(j, P("sim://pdms-1-10?seed=1&speed=2")) == "neutral"
    assert compare_urls(j, P("/dev/pts/7")) == "other"
    assert compare_urls(P("/dev/ttyACM0"), P("/dev/ttyACM1")) == "other"
    assert compare_urls(P("/dev/ttyACM0"), P("/dev/serial/by-id/usb-ST_Fin_123-if00")) == "other"
    with pytest.raises(SetupError, match=r"differs from the journal's sim://pdms-1-10\?seed=1&speed=max in seed, "
                                         r"which changes the data; resume with --device"):
        compare_urls(j, P("sim://pdms-1-10?seed=2&speed=max"))


def test_identity_mismatch_names_both_and_the_fix() -> None:
    info = SimpleNamespace(device_id="fin-0042", firmware_build_id="fw-1.3-abc")
    url = P("/dev/ttyACM1")
    assert identity_mismatch(("fin-0042", "fw-1.3-abc"), info, url) is None
    assert identity_mismatch(None, info, url) is None  # never connected: nothing to compare
    other = identity_mismatch(("fin-0007", "fw-1.3-abc"), info, url)
    assert other is not None and "is fin-0042 (firmware fw-1.3-abc), but this campaign ran on fin-0007" in other
    assert "finbench ports" in other and "start a new campaign" in other
    flashed = identity_mismatch(("fin-0042", "fw-1.2"), info, url)
    assert flashed is not None and "now runs firmware fw-1.3-abc" in flashed and "flash fw-1.2 back" in flashed


def test_the_journal_knows_the_last_device_and_its_identity() -> None:
    state = jn.JournalState(header={"device": "/dev/ttyACM0", "device_id": "fin-1", "firmware_build_id": "a"})
    assert current_device(state) == "/dev/ttyACM0" and journal_identity(state) == ("fin-1", "a")
    state.sessions += [{"event": "start", "device": "/dev/ttyACM1", "device_id": "fin-1", "firmware_build_id": "a"},
                       {"event": "halted", "reason": "x"}]
    assert current_device(state) == "/dev/ttyACM1"
    assert journal_identity(jn.JournalState(header={"device": "x"})) is None


LINK_DEAD = """
[campaign]
material = "rigid"
fin_id = "fin-l"
operator = "pytest"
device = "sim://rigid?seed=1&speed=max"
[gait]
cycles = 10
rest_s = 0.2
[grid]
frequency_hz = [1.0]
stroke_amplitude_deg = [15, 25]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


@pytest.mark.usefixtures("fin_sim")
def test_a_link_lost_in_every_attempt_halts_as_link_dead(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(LINK_DEAD)
    device = "sim://rigid?seed=1&speed=max&disconnect_every=150"  # every attempt loses the port well before its end
    r = subprocess.run([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--device", device, "--yes"],
                       cwd=tmp_path, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    line = next(ln for ln in r.stderr.splitlines() if "campaign halted" in ln)
    assert "campaign halted by the stop guard: link dead: lost 3 times in a row with no gait finished" in line
    assert "check the cable, the port and the controller's power" in line and "of tank time in 3 attempts" in line
    state = jn.read(tmp_path / "d")
    assert state.sessions[-1]["guard"] == "link_dead" and state.sessions[-1]["attempts"] == 3
    first = state.gaits["g0000_f1.000_s15_p15_o0_fwd"]
    assert first.state == "pending" and first.attempts == 3 and "link lost" in first.reason
    ok = subprocess.run([sys.executable, "-m", "bench", "resume", "d", "--device", "sim://rigid?seed=1&speed=max",
                         "--yes"], cwd=tmp_path, capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert ok.returncode == 0 and "campaign complete: 2 done" in ok.stdout, ok.stderr
