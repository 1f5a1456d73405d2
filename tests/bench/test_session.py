"""The device session (bench.session) against real fin-sim over a pty: connect, commands, the one fault watch, and
the runner and the closed loop's DevicePlant failing the same way on the same device fault. No mocks of the device."""

from __future__ import annotations

import datetime as dt
import io
from pathlib import Path

import numpy as np
import pytest

from analysis.closed_loop.device_plant import DevicePlant
from bench import calibration as cal
from bench import campaign as cp
from bench import campaign_dir
from bench import journal as jn
from bench.device import Received
from bench.progress import TerminalUI
from bench.runner import Context, Runner
from bench.session import FAULT_EVENTS, LATCHED_STATES, DeviceFaulted, Session, fault_in
from bench.transport import DeviceUrl, Link, open_link
from domain.gait import Gait
from protocol.messages import Estop, Event, EventKind, Samples, State, TareResult

pytestmark = pytest.mark.usefixtures("fin_sim")

SIM = "sim://rigid?seed=4&speed=max&grace_ms=200"
#: a host that stalls reading: fin-sim in lockstep waits its grace (50 ms), runs on freely and its watchdog trips
#: (docs/reliability.md: stall_every / stall_ms are fault options of the URL, grace_ms fin-sim's)
WATCHDOG_TRIP = "sim://rigid?seed=1&speed=max&grace_ms=50&stall_every=40&stall_ms=1000"
CAMPAIGN = """
[campaign]
material = "rigid"
fin_id = "fin-s"
operator = "pytest"
device = "{device}"
[sampling]
sample_rate_hz = 500
block_samples = 20
watchdog_ms = 250
[gait]
cycles = 3
rest_s = 0.2
settle_s = 0.1
[tare]
samples = 50
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [30]
pitch_amplitude_deg = [20]
stroke_pitch_offset_deg = [0]
directions = ["forward"]
"""


class KeptLink(Link):
    """One open link that several sessions use in turn (close() leaves it open): a device that keeps its state
    between host sessions, as a real controller does while its host program restarts."""

    def __init__(self, inner: Link) -> None:
        self.inner, self.url = inner, inner.url

    @property
    def timeout(self) -> float | None:  # type: ignore[override]
        return self.inner.timeout

    @timeout.setter
    def timeout(self, value: float | None) -> None:
        self.inner.timeout = value

    @property
    def lockstep(self) -> bool:
        return self.inner.lockstep

    @property
    def in_waiting(self) -> int:
        return self.inner.in_waiting

    def read(self, size: int = 1) -> bytes:
        return self.inner.read(size)

    def write(self, data: bytes) -> int | None:
        return self.inner.write(data)

    def close(self) -> None:
        pass


def take_until(session: Session, match, limit: int = 5000):  # noqa: ANN001, ANN201
    for _ in range(limit):
        r = session.next(timeout=10.0)
        assert r is not None, "no frame within 10 s"
        if match(r.message):
            return r.message
    raise AssertionError("no matching frame")


def test_connect_configures_every_channel_then_tare_gait_start_stop() -> None:
    seen: list[Received] = []
    with Session.open(SIM, handler=seen.append, sample_rate_hz=500, block_samples=20) as s:
        assert s.info is not None and s.info.device_id == "sim-rigid"
        assert s.status_at_connect is not None and s.status_at_connect.state == State.IDLE
        assert s.link.lockstep and s.device.heartbeat_s is None  # sim://: paced by heartbeats, no keep-alive
        s.tare(50)
        tare = take_until(s, lambda m: isinstance(m, TareResult))
        assert tare.samples == 50
        s.set_gait(Gait(2.0, 30.0, 20.0, 0.0), cycles=2)
        s.start()
        take_until(s, lambda m: isinstance(m, Event) and m.kind == EventKind.GAIT_DONE)
        s.stop()
        assert s.status().state == State.IDLE and s.nacks == 0
    tared = next(i for i, r in enumerate(seen) if isinstance(r.message, TareResult))
    blocks = [r.message for r in seen[tared:] if isinstance(r.message, Samples)]  # (before: the window at HELLO)
    assert blocks and all(b.period_us == 2000 and len(b.samples) == 20 for b in blocks)  # CONFIGUREd as asked
    assert {"cycle", "load_x", "supply"} <= set(blocks[-1].samples.dtype.names or ())
    assert any(isinstance(r.message, Event) and r.message.kind == EventKind.GAIT_STARTED for r in seen)


def test_the_fault_watch_raises_after_the_handler_has_the_frame() -> None:
    seen: list[Received] = []
    with Session.open(SIM, handler=seen.append) as s:
        s.command(Estop())
        with pytest.raises(DeviceFaulted, match="ESTOP"):
            take_until(s, lambda m: False)
    assert fault_in(seen[-1].message) is not None  # the fault frame was handed on (recorded) before the raise
    assert {EventKind.FAULT, EventKind.ESTOP, EventKind.WATCHDOG_TRIP} == FAULT_EVENTS
    assert {State.FAULT, State.ESTOP} == LATCHED_STATES


def test_a_latched_device_is_refused_with_the_fix_and_cleared_when_asked() -> None:
    inner = open_link(SIM)
    try:
        kept = KeptLink(inner)
        first = Session.open(SIM, open_link=lambda url: kept)
        first.command(Estop())
        with pytest.raises(DeviceFaulted, match=r"device sim-rigid is in ESTOP \(ESTOP\); clear the cause, then "
                                                r"reset the controller"):
            Session.open(SIM, open_link=lambda url: kept)
        with pytest.raises(DeviceFaulted, match="--clear-fault"):
            Session.open(SIM, open_link=lambda url: kept, fix="clear the cause, then `finbench resume DIR "
                                                              "--clear-fault`")
        cleared = Session.open(SIM, open_link=lambda url: kept, clear_fault=True)
        assert cleared.status_at_connect is not None and cleared.status_at_connect.state == State.ESTOP
        assert cleared.status().state == State.IDLE
    finally:
        inner.close()


def test_a_running_device_is_stopped_before_it_is_configured() -> None:
    inner = open_link(SIM)
    try:
        kept = KeptLink(inner)
        first = Session.open(SIM, open_link=lambda url: kept)
        first.set_gait(Gait(1.0, 20.0, 10.0, 0.0), cycles=100)
        first.start()
        take_until(first, lambda m: isinstance(m, Event) and m.kind == EventKind.GAIT_STARTED)
        second = Session.open(SIM, open_link=lambda url: kept, block_samples=10)  # CONFIGURE is for IDLE only
        assert second.status_at_connect is not None and second.status_at_connect.state == State.RUNNING
        assert second.status().state == State.IDLE
        block = take_until(second, lambda m: isinstance(m, Samples) and len(m.samples) == 10)
        assert block.period_us == 1000
    finally:
        inner.close()


def _runner(tmp_path: Path, device: str) -> tuple[Runner, cp.GaitStep]:
    c = cp.parse(CAMPAIGN.format(device=device), "session-test.toml")
    ctx = Context(c, tmp_path, DeviceUrl.parse(c.device), cal.nominal(), open_link,
                  TerminalUI(interactive=False, stream=io.StringIO()))
    return Runner(ctx, None, None), cp.plan(c)[0]  # type: ignore[arg-type]  # record_gait needs no journal


def test_runner_and_device_plant_raise_the_same_fault_type(tmp_path: Path) -> None:
    runner, step = _runner(tmp_path, WATCHDOG_TRIP)
    runner.connect()
    try:
        with pytest.raises(DeviceFaulted, match="WATCHDOG_TRIP") as by_runner:
            runner.record_gait(step)
    finally:
        runner.disconnect()
    assert list((tmp_path / "failed").glob(f"{step.gait_id}.attempt1.mcap"))  # the evidence is kept

    # the same watchdog fault either trips during a cycle (an EVENT) or, on a loaded machine whose first stall
    # comes before the session is up, is found latched at connect (FAULT (WATCHDOG)); both are this DeviceFaulted
    with pytest.raises(DeviceFaulted, match=r"WATCHDOG_TRIP|FAULT \(WATCHDOG\)") as by_plant:
        with DevicePlant.open(WATCHDOG_TRIP, watchdog_ms=250) as plant:  # stalls of 1 s trip 250 ms for sure
            for _ in range(100):
                plant.run_cycle(np.array([2.0, 30.0, 20.0, 0.0, 0]))
    assert type(by_runner.value) is type(by_plant.value) is DeviceFaulted


def test_resume_clear_fault_clears_a_device_latched_at_connect(tmp_path: Path) -> None:
    inner = open_link(SIM)
    try:
        kept = KeptLink(inner)
        Session.open(SIM, open_link=lambda url: kept).command(Estop())
        (tmp_path / "c.toml").write_text(CAMPAIGN.format(device=SIM))
        ui = TerminalUI(interactive=False, stream=io.StringIO())
        common = {"yes": True, "ui": ui, "open_link": lambda url: kept, "confirm": lambda item: True,
                  "now": dt.datetime.now(dt.UTC)}
        refused = campaign_dir.start(tmp_path / "c.toml", tmp_path / "d", None, **common)
        assert refused.exit_code == 2 and "campaign stopped: device sim-rigid is in ESTOP (ESTOP); clear the " \
            "cause, then `finbench resume DIR --clear-fault`" in refused.message
        faults = [s for s in jn.read(tmp_path / "d").sessions if s.get("event") == "fault"]
        assert len(faults) == 1 and faults[0]["at"] == "connect" and "ESTOP" in faults[0]["reason"]  # issue 20
        resumed = campaign_dir.resume(tmp_path / "d", None, None, clear_fault=True, **common)
        assert resumed.exit_code == 0 and "campaign complete: 1 done" in resumed.message
        assert "was in ESTOP: cleared (--clear-fault)" in ui.stream.getvalue()
    finally:
        inner.close()


class BareLink(Link):
    """A link that overrides nothing but the byte methods."""

    url, timeout = "bare://", 0.1

    @property
    def in_waiting(self) -> int:
        return 0

    def read(self, size: int = 1) -> bytes:
        return b""

    def write(self, data: bytes) -> int | None:
        return len(data)

    def close(self) -> None:
        pass


def test_a_link_without_overrides_reports_the_default_capabilities() -> None:
    bare = BareLink()
    assert bare.lockstep is False and bare.process is None and bare.mux is None
    sim = open_link("sim://rigid?seed=1")
    try:
        assert sim.lockstep is True and sim.process is not None and sim.process.poll() is None and sim.mux is None
    finally:
        sim.close()
    faulty = open_link("sim://rigid?seed=1&ber=1e-9")  # the fault link passes its inner link's capabilities on
    try:
        assert type(faulty).__name__ == "FaultLink" and faulty.lockstep is True and faulty.process is not None
    finally:
        faulty.close()
    can = open_link("can://virtual/finbench-session-caps?node=1")
    try:
        assert can.mux is not None and can.lockstep is False and can.process is None
    finally:
        can.close()
