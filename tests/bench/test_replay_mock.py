"""The replay mock with a scripted host and a fake clock: deadlines, rebasing, re-sequencing, ACK addressing."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bench.replay.mock import ReplayMock, ReplayRefused
from bench.replay.script import Script, load
from protocol.framing import FrameDecoder, FrameEncoder
from protocol.messages import BY_TYPE, Ack, Configure, GetStatus, Heartbeat, Hello, Info, Samples, SetGait

SOURCE = Path(__file__).resolve().parents[2] / "recordings" / "rigid" / "backward"


@pytest.fixture(scope="module")
def script() -> Script:
    return load(SOURCE)


def _connect(mock: ReplayMock, enc: FrameEncoder, now: float) -> list[bytes]:
    mock.host_bytes(enc.encode(Hello(protocol_major=1, protocol_minor=0)), now)
    mock.host_bytes(enc.encode(GetStatus()), now)
    mock.host_bytes(enc.encode(Configure(sample_rate_hz=200, channels=0xFF, block_samples=20, watchdog_ms=1000)), now)
    out = []
    while (got := mock.poll(now))[0]:
        out.append(got[0])
    return out


def _serve(mock: ReplayMock, late_s: float = 0.0) -> tuple[list[bytes], dict[int, int]]:
    """Runs the whole script: each recorded command is sent `late_s` after the stream starts waiting for it."""
    enc, now = FrameEncoder(), 100.0
    out = _connect(mock, enc, now)
    sent_seq: dict[int, int] = {}
    while True:
        data, wake = mock.poll(now)
        if data:
            out.append(data)
            mock.host_bytes(enc.encode(Heartbeat(host_time_ms=0)), now)  # heartbeats are never matched
            continue
        if wake is not None:
            now = wake
            continue
        if mock.blocked_on() is None:
            return out, sent_seq
        now += late_s
        c = mock.script.commands[mock.matched]
        sent_seq[c.type] = enc.seq
        mock.host_bytes(enc.encode(BY_TYPE[c.type].decode(c.payload)), now)


def test_deadlines_follow_the_log_times_at_speed_10(script: Script) -> None:
    mock = ReplayMock(script, speed=10)
    _serve(mock)
    logs_ns = np.array([c.log_ns for c in script.chunks], dtype=np.int64)
    deadline = np.array(mock.timing.deadline)
    assert len(deadline) == len(script.chunks)
    assert np.allclose(deadline - deadline[0], (logs_ns - logs_ns[0]) * 1e-9 / 10, rtol=0, atol=1e-9)
    assert np.array_equal(mock.timing.sent, mock.timing.deadline)


def test_a_late_command_moves_the_schedule_by_its_lateness(script: Script) -> None:
    on_time, late = ReplayMock(script, speed=1), ReplayMock(script, speed=1)
    _serve(on_time)
    _serve(late, late_s=0.5)
    shift = np.array(late.timing.deadline) - np.array(on_time.timing.deadline)
    assert shift[0] == pytest.approx(0.0)
    assert shift[-1] > 0 and np.all(np.diff(shift) >= -1e-9)  # only ever later, never a burst to catch up
    assert shift[-1] <= 0.5 * len(script.commands) + 1e-6


def test_host_sees_one_clean_sequence_and_acks_with_its_own_seq(script: Script) -> None:
    mock = ReplayMock(script, speed=None)
    out, sent_seq = _serve(mock)
    dec = FrameDecoder()
    frames = dec.feed(b"".join(out))
    assert dec.errors["sequence_gap"] == 0 and dec.errors["crc"] == 0
    assert isinstance(frames[0].message, Info) and frames[0].message.firmware_build_id.startswith("fin-sim")
    acks = {f.message.command: f.message.command_seq for f in frames if isinstance(f.message, Ack)}
    assert acks[SetGait.TYPE] == sent_seq[SetGait.TYPE]
    n_samples = sum(f.name == "SAMPLES" for f in frames)
    assert n_samples >= sum(1 for f in script.frames if f.type == Samples.TYPE)  # every recorded block + pre-roll


def test_a_gait_not_in_the_recording_is_refused_by_name(script: Script) -> None:
    mock, enc = ReplayMock(script, speed=None), FrameEncoder()
    _connect(mock, enc, 0.0)
    c = script.commands[0]
    mock.host_bytes(enc.encode(BY_TYPE[c.type].decode(c.payload)), 0.0)  # the recorded TARE
    other = SetGait(frequency_hz=1.5, stroke_amplitude_deg=40, pitch_amplitude_deg=20, stroke_pitch_offset_deg=0,
                    cycles=10, direction=0)
    with pytest.raises(ReplayRefused, match=r"gait f1\.500_s40_p20_o0_fwd \(10 cycles\), which is not in the "
                                            r"recording \(next there: g0000_f1\.250_s32\.5_p32_o-22\.5_bwd"):
        mock.host_bytes(enc.encode(other), 0.0)


def _rt_permitted() -> bool:
    """Whether this process may enter SCHED_FIFO (tried and undone)."""
    import os

    try:
        before = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except (OSError, AttributeError):
        return False
    os.sched_setscheduler(0, *before)
    return True


@pytest.mark.parametrize("speed, env, expect_rt", [(1.0, None, True), (1.0, "0", False), (10.0, None, False),
                                                    (None, None, False)])
def test_timed_replay_reads_in_the_real_time_class_where_permitted(script: Script, monkeypatch: pytest.MonkeyPatch,
                                                                   speed: float | None, env: str | None,
                                                                   expect_rt: bool) -> None:
    import os

    from bench.transport import replay as rp

    if env is not None:
        monkeypatch.setenv(rp.RT_ENV, env)
    before, permitted = os.sched_getscheduler(0), _rt_permitted()
    link = rp.ReplayLink("replay://t", ReplayMock(script, speed=speed))
    assert link.real_time == (expect_rt and permitted)
    if link.real_time:
        assert os.sched_getscheduler(0) & ~getattr(os, "SCHED_RESET_ON_FORK", 0) == os.SCHED_FIFO
        assert link._spin_s == rp.SPIN_RT_S
    link.close()
    assert os.sched_getscheduler(0) == before  # the previous class restored

