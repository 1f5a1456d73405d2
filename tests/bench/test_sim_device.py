"""fin-sim over a real pseudo-terminal, driven by bench.device (no mocks): the issue's acceptance from Python."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pytest

from bench.device import Device, NackError
from bench.transport import TransportError, open_link
from protocol.messages import (
    Direction,
    Estop,
    Event,
    EventKind,
    FaultFlag,
    FixtureKind,
    Samples,
    SetGait,
    SimFixture,
    SimTruth,
    Start,
    State,
    Status,
    Stop,
)

pytestmark = pytest.mark.usefixtures("fin_sim")

POT_DEG_PER_COUNT = 270.0 / 65536.0  # nominal scaling (domain/channels.toml), restated as the test oracle


def gait(f: float = 1.0, stroke: float = 30.0, pitch: float = 20.0, cycles: int = 10,
         direction: int = Direction.FORWARD, offset: float = 0.0) -> SetGait:
    return SetGait(frequency_hz=f, stroke_amplitude_deg=stroke, pitch_amplitude_deg=pitch,
                   stroke_pitch_offset_deg=offset, cycles=cycles, direction=direction)


@dataclass
class Stream:
    blocks: list[Samples] = field(default_factory=list)
    payloads: list[bytes] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    statuses: list[Status] = field(default_factory=list)
    truths: list[SimTruth] = field(default_factory=list)

    def samples(self) -> np.ndarray:
        return np.concatenate([b.samples for b in self.blocks]) if self.blocks else np.zeros(0)

    def kinds(self) -> list[int]:
        return [e.kind for e in self.events]


def read(dev: Device, stream: Stream, until=None, timeout: float = 30.0) -> Stream:
    """Reads frames into stream until until(message) is true (or, with until=None, for `timeout` wall seconds)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        f = dev.next_frame(timeout=min(1.0, max(deadline - time.monotonic(), 0.01)))
        if f is None:
            continue
        m = f.message
        if isinstance(m, Samples):
            stream.blocks.append(m)
            stream.payloads.append(f.payload)
        elif isinstance(m, Event):
            stream.events.append(m)
        elif isinstance(m, Status):
            stream.statuses.append(m)
        elif isinstance(m, SimTruth):
            stream.truths.append(m)
        if until is not None and until(m):
            return stream
    if until is not None:
        raise AssertionError(f"condition not met within {timeout} s; events {stream.kinds()}")
    return stream


def is_event(kind: int):
    return lambda m: isinstance(m, Event) and m.kind == kind


def is_boundary(cycle: int):
    return lambda m: isinstance(m, Event) and m.kind == EventKind.CYCLE_BOUNDARY and m.cycle == cycle


def blocks_after(stream: Stream, index: int) -> np.ndarray:
    s = stream.samples()
    first = stream.blocks[0].first_index
    return s[index - first:]


@pytest.fixture
def dev():
    d = Device.open("sim://pdms-1-10?seed=3&speed=max")
    yield d
    d.close()


def test_hello_info(dev):
    assert dev.info is not None
    assert dev.info.protocol_major == 1
    assert dev.info.sample_rate_hz == 1000 and dev.info.control_rate_hz == 1000
    assert dev.info.watchdog_ms == 250
    assert dev.info.device_id == "sim-pdms-1-10"
    assert dev.stats()["crc"] == 0


def test_ten_cycles_stream_samples_and_events(dev):
    dev.request(gait(f=1.0, stroke=30.0, pitch=20.0, cycles=10))
    dev.request(Start())
    s = read(dev, Stream(), until=is_event(EventKind.GAIT_DONE))
    kinds = s.kinds()
    assert kinds.count(EventKind.GAIT_STARTED) == 1
    assert kinds.count(EventKind.CYCLE_BOUNDARY) >= 10
    assert kinds[-1] == EventKind.GAIT_DONE
    start = next(e for e in s.events if e.kind == EventKind.GAIT_STARTED)
    done = s.events[-1]
    # contiguous blocks, 1 kHz
    firsts = [b.first_index for b in s.blocks]
    assert all(b.first_index + len(b.samples) == n for b, n in zip(s.blocks, firsts[1:], strict=False))
    assert all(b.period_us == 1000 for b in s.blocks)
    duration_s = (done.device_time_us - start.device_time_us) * 1e-6
    assert duration_s == pytest.approx(11.0, abs=0.05)  # 10 cycles + half-cycle ramps in and out
    gait_samples = done.sample_index - start.sample_index
    assert gait_samples == pytest.approx(duration_s * 1000, abs=2)
    assert s.samples()["cycle"].max() == 11
    steady = s.samples()[(s.samples()["cycle"] >= 3) & (s.samples()["cycle"] <= 8)]
    stroke = (steady["stroke_pot"].astype(float) - 32768) * POT_DEG_PER_COUNT
    measured = (np.percentile(stroke, 99.5) - np.percentile(stroke, 0.5)) / 2
    assert measured == pytest.approx(30.0, abs=3.0)  # 1 Hz, 30 deg is well inside the attainable region
    assert np.abs(steady["cmd_stroke"]).max() == pytest.approx(3000, abs=5)
    read(dev, s, until=lambda m: isinstance(m, Status))  # the state change follows the event
    assert s.statuses[-1].state == State.IDLE
    assert len(s.truths) >= 10


def stroke_span_deg(samples: np.ndarray) -> float:
    deg = (samples["stroke_pot"].astype(float) - 32768) * POT_DEG_PER_COUNT
    return float(deg.max() - deg.min())


def test_stop_ramps_out_and_rests(dev):
    dev.request(gait(cycles=100))
    dev.request(Start())
    s = read(dev, Stream(), until=is_boundary(2))
    dev.request(Stop())
    read(dev, s, until=is_event(EventKind.STOPPED))
    stopped = s.events[-1]
    read(dev, s, until=lambda m: isinstance(m, Status))
    assert s.statuses[-1].state == State.IDLE
    read(dev, s, until=lambda m: isinstance(m, Samples) and m.first_index > stopped.sample_index + 1000)
    rest = blocks_after(s, stopped.sample_index + 500)
    assert stroke_span_deg(rest) < 2.0
    assert np.all(rest["cmd_stroke"] == 0)


def test_estop_stops_actuators(dev):
    dev.request(gait(cycles=100, stroke=40.0))
    dev.request(Start())
    s = read(dev, Stream(), until=is_boundary(2))
    dev.request(Estop())
    read(dev, s, until=is_event(EventKind.ESTOP))
    estop = s.events[-1]
    read(dev, s, until=lambda m: isinstance(m, Status))
    assert s.statuses[-1].state == State.ESTOP
    assert s.statuses[-1].fault_flags & FaultFlag.ESTOP
    read(dev, s, until=lambda m: isinstance(m, Samples) and m.first_index > estop.sample_index + 1500)
    rest = blocks_after(s, estop.sample_index + 1000)
    assert stroke_span_deg(rest) < 2.0
    assert np.all(rest["cmd_stroke"] == 0)
    currents = (rest["stroke_current"].astype(float) - 32768) * 10 / 65536
    assert np.abs(currents).mean() < 0.2  # bridge off: quiescent current and noise only


def test_out_of_range_gait_refused(dev):
    with pytest.raises(NackError) as exc:
        dev.request(gait(f=5.0))
    assert exc.value.reason == "OUT_OF_RANGE" and exc.value.state == "IDLE"
    with pytest.raises(NackError) as exc:
        dev.request(gait(stroke=75.0))
    assert exc.value.reason == "OUT_OF_RANGE"


def test_wrong_state_refused(dev):
    with pytest.raises(NackError) as exc:
        dev.request(Start())
    assert exc.value.reason == "BAD_STATE" and exc.value.state == "IDLE"


def test_silent_host_trips_watchdog():
    with Device.open("sim://rigid?seed=1&speed=max&grace_ms=300") as d:
        d.request(gait(cycles=50))
        d.request(Start())
        s = read(d, Stream(), until=is_event(EventKind.GAIT_STARTED))
        time.sleep(1.0)  # silent: no reads, no heartbeats
        read(d, s, until=is_event(EventKind.WATCHDOG_TRIP), timeout=10)
        trip = s.events[-1]
        read(d, s, until=lambda m: isinstance(m, Status) and m.state == State.FAULT)
        assert s.statuses[-1].fault_flags & FaultFlag.WATCHDOG
        started = next(e for e in s.events if e.kind == EventKind.GAIT_STARTED)
        # in simulated time: 250 ms after the last heartbeat applied (at most the 200 ms lockstep window before the
        # start), never before 250 ms of session time (exact timing: firmware/tests/test_device.c)
        assert trip.device_time_us >= 250_000
        assert trip.device_time_us - started.device_time_us <= 250_000 + 200_000
        read(d, s, until=lambda m: isinstance(m, Samples) and m.first_index > trip.sample_index + 1500)
        assert stroke_span_deg(blocks_after(s, trip.sample_index + 1000)) < 2.0


def scripted_session(speed: str) -> list[bytes]:
    with Device.open(f"sim://pdms-1-20?seed=7&speed={speed}") as d:
        d.request(gait(f=2.0, stroke=35.0, pitch=25.0, cycles=3))
        d.request(Start())
        s = read(d, Stream(), until=is_boundary(2))
        d.request(Stop())
        read(d, s, until=is_event(EventKind.STOPPED))
        read(d, s, until=lambda m: isinstance(m, Samples) and m.first_index > s.events[-1].sample_index + 200)
        return s.payloads


def test_same_seed_same_bytes_at_any_speed():
    fast = scripted_session("max")
    slow = scripted_session("20")
    n = min(len(fast), len(slow))
    assert n > 40
    assert fast[:n] == slow[:n]


def mean_thrust(direction: int) -> float:
    with Device.open("sim://rigid?seed=2&speed=max") as d:
        d.request(gait(f=1.0, stroke=40.0, pitch=30.0, cycles=4, direction=direction))
        d.request(Start())
        s = read(d, Stream(), until=is_event(EventKind.GAIT_DONE))
        steady = [t.thrust_n for t in s.truths if 1 <= t.cycle <= 4]
        assert len(steady) == 4
        return float(np.mean(steady))


def test_backward_gait_gives_negative_thrust():
    forward, backward = mean_thrust(Direction.FORWARD), mean_thrust(Direction.BACKWARD)
    assert forward > 0.05
    assert backward < -0.05


def test_bad_urls_name_the_problem():
    with pytest.raises(TransportError, match="unknown material 'steel'.*rigid"):
        open_link("sim://steel")
    with pytest.raises(TransportError, match="unknown option 'loss'"):
        open_link("sim://rigid?loss=0.1")
    with pytest.raises(TransportError, match="unknown device URL scheme 'foo://'"):
        open_link("foo://x")


def _gaps(blocks: list[Samples]) -> int:
    """Samples missing between consecutive SAMPLES blocks (by sample index)."""
    return sum(b.first_index - (a.first_index + len(a.samples)) for a, b in zip(blocks, blocks[1:], strict=False))


def _stall_reading(url: str, stall_s: float = 2.0) -> tuple[int, int]:
    """Runs a gait, stops reading for `stall_s` wall seconds (longer than the pty holds), reads on; (gaps, dropped)."""
    with Device.open(url) as d:
        d.request(gait(cycles=50))
        d.request(Start())
        s = read(d, Stream(), until=is_event(EventKind.GAIT_STARTED))
        time.sleep(stall_s)  # a slow host: nothing read, no heartbeats
        resumed = s.blocks[-1].first_index if s.blocks else 0
        read(d, s, until=lambda m: isinstance(m, Samples) and m.first_index > resumed + 3000)
        status = d.status()
        return _gaps(s.blocks), status.samples_dropped


def test_slow_host_in_lockstep_loses_no_sample():
    # the grace runs out (the host is silent), fin-sim runs on and the watchdog trips in simulated time, but a full
    # pty makes simulated time wait: in lockstep no block is ever dropped
    gaps, dropped = _stall_reading("sim://rigid?seed=1&speed=max&grace_ms=300")
    assert gaps == 0 and dropped == 0


def test_real_time_pacing_drops_what_a_slow_host_misses_and_counts_it():
    # speed=1 behaves as the board: it does not wait for the host, so a host that stops reading loses samples, and
    # every one of them is counted in STATUS.samples_dropped
    gaps, dropped = _stall_reading("sim://rigid?seed=1&speed=1")
    assert gaps > 0
    assert dropped == gaps



def _mean_counts(dev: Device, field: str, blocks: int = 10) -> float:
    """Mean raw counts of one field over `blocks` SAMPLES blocks read after the last command (the first is skipped:
    it may have begun before)."""
    dev.drain()
    got: list[np.ndarray] = []
    while len(got) < blocks + 1:
        f = dev.next_frame(timeout=5.0)
        assert f is not None, "no samples"
        if isinstance(f.message, Samples):
            got.append(f.message.samples[field].astype(float))
    return float(np.concatenate(got[1:]).mean())


def test_sim_fixture_poses_the_fin_and_hangs_loads(dev):
    dev.request(SimFixture(kind=FixtureKind.POSE, stroke_deg=30.0, pitch_deg=-20.0, motors_off=1))
    stroke = (_mean_counts(dev, "stroke_pot") - 32768) * POT_DEG_PER_COUNT
    pitch = (_mean_counts(dev, "pitch_pot") - 32768) * POT_DEG_PER_COUNT
    assert stroke == pytest.approx(30.0, abs=0.5) and pitch == pytest.approx(-20.0, abs=0.5)  # board errors <0.5
    zero_x = _mean_counts(dev, "load_x")
    dev.request(SimFixture(kind=FixtureKind.MASS, force_x_n=2.0, motors_off=1))
    loaded = (_mean_counts(dev, "load_x") - zero_x) * 20 / 65536
    assert loaded == pytest.approx(2.0, rel=0.02)
    with pytest.raises(NackError) as exc:  # the angle range of protocol/definition.toml
        dev.request(SimFixture(kind=FixtureKind.POSE, stroke_deg=120.0))
    assert exc.value.reason == "OUT_OF_RANGE"
    dev.request(SimFixture(kind=FixtureKind.RELEASE))
    assert (_mean_counts(dev, "load_x") - zero_x) * 20 / 65536 == pytest.approx(0.0, abs=0.05)
    dev.request(gait(cycles=100))
    dev.request(Start())
    with pytest.raises(NackError) as exc:  # IDLE only
        dev.request(SimFixture(kind=FixtureKind.POSE))
    assert exc.value.reason == "BAD_STATE" and exc.value.state == "RUNNING"
    dev.request(SimFixture(kind=FixtureKind.RELEASE))  # release is always accepted
