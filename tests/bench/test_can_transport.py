"""The protocol over CAN: python-can's slcan interface to fin-bus (real core + plant per node on one pty bus)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import can
import numpy as np
import pytest

from analysis.dataset import read_table
from bench.device import Device
from bench.transport import open_link
from bench.transport.base import TransportError
from bench.transport.can import parse_can_url
from bench.transport.can_bus import acquire, release
from bench.transport.can_sim import FinBus
from domain.recording.can_frames import CapturedFrame, read_can_frames, write_capture
from protocol import messages as m

pytestmark = pytest.mark.usefixtures("fin_sim")  # builds firmware/build (fin-sim and fin-bus)
ROOT = Path(__file__).resolve().parents[2]


def _run_gait(dev: Device, cycles: int = 2) -> tuple[int, list[str]]:
    """SET_GAIT, START, SAMPLES until GAIT_DONE; returns the sample count and the event kinds seen."""
    dev.request(m.SetGait(2.0, 30.0, 20.0, 0.0, cycles, m.Direction.FORWARD))
    dev.request(m.Start())
    samples, events = 0, []
    for frame in dev.frames(timeout=10):
        if frame.name == "SAMPLES":
            samples += len(frame.message.samples)
        elif frame.name == "EVENT":
            events.append(m.EventKind(frame.message.kind).name)
            if frame.message.kind == m.EventKind.GAIT_DONE:
                break
    return samples, events


@pytest.mark.parametrize("fd", [False, True], ids=["classic", "fd"])
def test_hello_set_gait_start_samples_stop_over_slcan(fd: bool) -> None:
    with FinBus({1: ("pdms-1-10", 1)}, fd=fd) as bus:
        with Device.open(bus.url(1)) as dev:
            info = dev.connect() if getattr(dev, "info", None) is None else dev.info
            assert info.protocol_major == m.PROTOCOL_MAJOR and info.device_id.startswith("n01-")
            samples, events = _run_gait(dev)
            assert samples > 1000 and "GAIT_STARTED" in events and events[-1] == "GAIT_DONE"
            dev.request(m.SetGait(1.0, 20.0, 10.0, 0.0, 50, m.Direction.FORWARD))
            dev.request(m.Start())
            dev.request(m.Stop())
            dev.wait_for(lambda f: f.name == "EVENT" and f.message.kind == m.EventKind.STOPPED, timeout=10)
            stats = dev.stats()
            assert stats["crc"] == 0 and stats["sequence_gap"] == 0 and stats["frames_lost"] == 0


def test_estop_broadcast_stops_every_node() -> None:
    with FinBus({1: ("pdms-1-10", 1), 2: ("rigid", 2)}) as bus:
        devs = [Device.open(bus.url(n)) for n in (1, 2)]
        try:
            for dev in devs:
                dev.request(m.SetGait(1.0, 20.0, 10.0, 0.0, 100, m.Direction.FORWARD))
                dev.request(m.Start())
            mux = devs[0].link.mux  # type: ignore[attr-defined]
            assert mux is devs[1].link.mux  # type: ignore[attr-defined]  # one shared bus
            mux.send_message(m.Estop(), 0, 0)  # node 0: every node
            for dev in devs:
                dev.wait_for(lambda f: f.name == "EVENT" and f.message.kind == m.EventKind.ESTOP, timeout=10)
                assert dev.status().state == m.State.ESTOP
        finally:
            for dev in devs:
                dev.close()


def test_blf_and_asc_export_read_back_the_same_frames(tmp_path: Path) -> None:
    from bench.cli_can import write_frames

    captured: list[CapturedFrame] = []
    with FinBus({3: ("rigid", 1)}) as bus:
        with Device.open(bus.url(3)) as dev:
            dev.link.mux.captures.append(captured.append)  # type: ignore[attr-defined]
            _run_gait(dev, cycles=1)
    assert len(captured) > 500 and {c.direction for c in captured} == {"rx", "tx"}
    capture = tmp_path / "capture.mcap"
    with open(capture, "wb") as fh:
        write_capture(fh, captured)
    assert read_can_frames(capture) == [
        CapturedFrame(int(c.timestamp * 1e9) / 1e9, c.direction, c.can_id, c.data, c.fd) for c in captured]
    for suffix in (".blf", ".asc"):
        out = tmp_path / f"x{suffix}"
        run = _finbench_cli_can(capture, out)
        assert run.exit_code == 0, run.output
        back = list(can.LogReader(str(out)))
        assert [(b.arbitration_id, bytes(b.data)) for b in back] == [(c.can_id, c.data) for c in captured]
        assert all(b.is_extended_id for b in back)
    assert write_frames(captured[:3], tmp_path / "y.blf") == 3


def _finbench_cli_can(capture: Path, out: Path):  # type: ignore[no-untyped-def]
    from click.testing import CliRunner

    from bench.cli_can import can_export

    return CliRunner().invoke(can_export, [str(capture), "-o", str(out)])


def test_can_url_errors_are_one_line() -> None:
    with pytest.raises(TransportError, match="unknown CAN interface 'kvaserx'"):
        open_link("can://kvaserx/0?node=1")
    with pytest.raises(TransportError, match="needs node"):
        parse_can_url("can://virtual/x")
    with pytest.raises(TransportError, match="outside 1..63"):
        parse_can_url("can://virtual/x?node=64")
    assert parse_can_url("can://socketcan/can0?node=2&fd=1")[:4] == ("socketcan", "can0", 2, True)


def test_virtual_bus_links_share_one_bus() -> None:
    a = open_link("can://virtual/finbench-test?node=1")
    b = open_link("can://virtual/finbench-test?node=2")
    try:
        assert a.mux is b.mux and a.mux.users == 2  # type: ignore[attr-defined]
        peer = acquire("virtual", "finbench-test-peer")  # an independent bus object sees what the links send
        release(peer)
    finally:
        a.close()
        b.close()


CAMPAIGN = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-can"
operator = "pytest"
device = "{device}"
[gait]
cycles = 4
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [20, 35]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def _finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_campaign_over_can_gives_the_serial_dataset(tmp_path: Path) -> None:
    results = {}
    with FinBus({1: ("pdms-1-10", 3)}, fd=True) as bus:
        for name, url in (("serial", "sim://pdms-1-10?seed=3&speed=max"), ("can", bus.url(1))):
            (tmp_path / f"{name}.toml").write_text(CAMPAIGN.format(device=url))
            run = _finbench("run", f"{name}.toml", "--out", f"rec-{name}", "--yes", cwd=tmp_path)
            assert run.returncode == 0, run.stderr[-2000:]
            ex = _finbench("extract", f"rec-{name}", "-o", f"ds-{name}", cwd=tmp_path)
            assert ex.returncode == 0, ex.stderr[-2000:]
            results[name] = read_table(tmp_path / f"ds-{name}", "gaits").sort_values("gait_id").reset_index()
    s, c = results["serial"], results["can"]
    assert list(s["gait_id"]) == list(c["gait_id"]) and len(s) == 2
    assert not c["flag_sample_gap"].any() and (c["cycles_used"] == s["cycles_used"]).all()
    for col, std in (("thrust_n", "thrust_std_n"), ("power_w", "power_std_w"), ("truth_thrust_n", "thrust_std_n")):
        noise = 3 * np.maximum(s[std], c[std]) + 0.005
        assert ((s[col] - c[col]).abs() <= noise).all(), (col, list(s[col]), list(c[col]))
    assert ((s["measured_stroke_amplitude_deg"] - c["measured_stroke_amplitude_deg"]).abs() < 0.5).all()
    # CAN traffic travels inside the campaign's recordings and exports to BLF for existing CAN tools
    recording = sorted((tmp_path / "rec-can").glob("*.mcap"))[0]
    assert "/can/frames" in {ch.topic for ch in _summary(recording).channels.values()}
    assert "/can/frames" not in {ch.topic for ch in _summary(sorted((tmp_path / "rec-serial").glob("*.mcap"))[0])
                                 .channels.values()}
    blf = tmp_path / "gait.blf"
    exp = _finbench("can-export", str(recording), "-o", str(blf), cwd=tmp_path)
    assert exp.returncode == 0, exp.stderr[-2000:]
    with can.BLFReader(str(blf)) as reader:
        frames = list(reader)
    assert len(frames) > 100 and all(f.is_extended_id for f in frames)


def _summary(path: Path):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return make_reader(fh).get_summary()
