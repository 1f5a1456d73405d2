"""replay://RECORDING?speed=X|max: a recording (campaign directory or one .mcap) answering as the device did.

An in-process link: reads wait on the mock's absolute deadlines; each read call returns bytes of one recorded read
chunk, so the host sees the chunks the recording's host saw. A command the recording does not hold raises
TransportError from write() with one line naming the gait and the recording (after which STOP is still
acknowledged, so the host can stop its actuators); a host that stops sending what the recording needs raises it
from read() after `stall_s` seconds of waiting with everything delivered. docs/replay.md.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable
from pathlib import Path

from bench.replay.mock import ReplayMock, ReplayRefused
from bench.replay.script import ScriptError, load, recording_paths
from bench.transport.base import Link, TransportError
from bench.transport.url import DeviceUrl

REPLAY_OPTIONS = ("speed", "stall_s")
NEUTRAL_OPTIONS = frozenset(REPLAY_OPTIONS)  #: pacing only: the recording's data is the same at any speed
SPIN_S = 0.0005  #: the last half millisecond before a deadline is waited out by yielding, not sleeping
#: with the real-time class the sleep itself wakes on time (no timer slack, no queueing behind other jobs): only the
#: last 0.1 ms is spun, so the spin costs at most a tenth of a core at 1,000 chunks/s
SPIN_RT_S = 0.0001
RT_PRIORITY = 1  #: SCHED_FIFO priority of the replay's reading thread (the lowest: above every normal process)
#: the real-time class only up to this speed: faster replays keep the host busy, and a busy real-time thread would
#: starve every other process on its core
RT_MAX_SPEED = 1.0
RT_ENV = "FINBENCH_REPLAY_RT"  #: "0" keeps the normal scheduling class
STALL_S = 3.0  #: wall seconds the stream may wait for a host command once the host has everything before it


def parse_replay_url(url: str | DeviceUrl) -> tuple[Path, float | None, float]:
    """replay://PATH?speed=X|max&stall_s=S -> (path, speed or None for max, stall_s); one-line TransportError."""
    url = DeviceUrl.parse(url)
    path = Path(url.target)
    if not str(path) or str(path) == ".":
        raise TransportError(f"no recording in {url}: give replay://DIR (a campaign directory) or replay://FILE.mcap")
    options = dict(url.options)
    for key in options:
        if key not in REPLAY_OPTIONS:
            raise TransportError(f"unknown option '{key}' in {url} (valid: {', '.join(REPLAY_OPTIONS)})")
    return path, parse_speed(options.get("speed", "1"), url), _stall_s(options.get("stall_s"), url)


def _stall_s(text: str | None, url: DeviceUrl) -> float:
    """stall_s: a finite number of seconds >= 0 (nan refused); TransportError otherwise."""
    if text is None:
        return STALL_S
    try:
        value = float(text)
        if math.isfinite(value) and value >= 0:
            return value
    except ValueError:
        pass
    raise TransportError(f"bad stall_s '{text}' in {url} (seconds, a number >= 0)")


def parse_speed(text: str, where: str) -> float | None:
    """'max' -> None, a positive number -> float; TransportError otherwise."""
    if text == "max":
        return None
    try:
        speed = float(text)
        if math.isfinite(speed) and speed > 0:  # nan and inf refused
            return speed
    except ValueError:
        pass
    raise TransportError(f"bad speed '{text}' in {where} (a positive number or max)")


class ReplayLink(Link):
    """A Link (bench.transport.base) served by a ReplayMock."""

    def __init__(self, url: str, mock: ReplayMock, stall_s: float = STALL_S,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep) -> None:
        self.url, self.mock, self.stall_s = url, mock, stall_s
        self.timeout: float | None = 0.1
        self.clock, self.sleep = clock, sleep
        self._current = b""
        self._stalled_since: float | None = None
        self._closed = False
        self._spin_s = SPIN_S
        self._restore: tuple[int, os.sched_param] | None = None
        if mock.speed is not None and mock.speed <= RT_MAX_SPEED and os.environ.get(RT_ENV, "1") != "0":
            self._real_time()

    def _real_time(self) -> None:
        """The calling (reading) thread into SCHED_FIFO where the system permits it (root or CAP_SYS_NICE, an
        RLIMIT_RTPRIO); otherwise the normal class with the longer spin. close() restores the previous class."""
        if not hasattr(os, "sched_setscheduler"):
            return
        try:
            before = (os.sched_getscheduler(0), os.sched_getparam(0))
            flags = getattr(os, "SCHED_RESET_ON_FORK", 0)  # children (fin-sim, tools) start in the normal class
            os.sched_setscheduler(0, os.SCHED_FIFO | flags, os.sched_param(RT_PRIORITY))
        except (OSError, AttributeError):
            return
        self._restore, self._spin_s = before, SPIN_RT_S

    @property
    def real_time(self) -> bool:
        """Whether the reading thread runs in the real-time class."""
        return self._restore is not None

    @property
    def in_waiting(self) -> int:
        """Bytes left of the chunk being read (the next chunk 'arrives' with the next read)."""
        return len(self._current)

    def read(self, size: int = 1) -> bytes:
        """Up to `size` bytes of one recorded chunk, waiting at most `timeout` seconds for it to be due."""
        if self._closed:
            raise TransportError(f"{self.url}: read after close")
        if not self._current:
            self._current = self._wait_chunk()
        out, self._current = self._current[:size], self._current[size:]
        return out

    def _wait_chunk(self) -> bytes:
        end = None if self.timeout is None else self.clock() + self.timeout
        while True:
            now = self.clock()
            data, wake = self.mock.poll(now)
            if data:
                self._stalled_since = None
                return data
            if data is not None:
                continue  # an empty synthesized answer: look again
            self._check_stall(now, wake)
            if end is not None and now >= end:
                return b""
            until = min(x for x in (wake, end, now + 0.05) if x is not None)
            if until - now > self._spin_s:
                self.sleep(until - now - self._spin_s)
            elif until > now:
                self.sleep(0)  # the last stretch: yield, then look again (sleep() alone overshoots by ~0.1 ms+)

    def _check_stall(self, now: float, wake: float | None) -> None:
        blocked = self.mock.blocked_on() if wake is None else None
        if blocked is None:
            self._stalled_since = None
            return
        if self._stalled_since is None:
            self._stalled_since = now
        elif now - self._stalled_since >= self.stall_s:
            self.mock.refused = blocked
            raise TransportError(f"{blocked} (waited {self.stall_s:g} s)")

    def write(self, data: bytes) -> int:
        """Hand host bytes to the mock; TransportError (one line) when the recording does not hold a command."""
        if self._closed:
            raise TransportError(f"{self.url}: write after close")
        try:
            self.mock.host_bytes(bytes(data), self.clock())
        except ReplayRefused as exc:
            self.mock.refused = str(exc)
            raise TransportError(str(exc)) from None
        return len(data)

    def close(self) -> None:
        self._closed = True
        if self._restore is not None:
            policy, param = self._restore
            self._restore = None
            try:
                os.sched_setscheduler(0, policy, param)
            except OSError:
                pass


def recorded_material(url: str | DeviceUrl) -> str | None:
    """The fin material a replay:// URL's recording was made with (for the campaign check), None if unknown."""
    from bench import journal as jn
    from bench.replay.script import recording_paths

    path, _, _ = parse_replay_url(url)
    try:
        if path.is_dir():
            return str(jn.read(path).header.get("material")) or None
        from domain.recording.reader import read_recording

        return read_recording(recording_paths(path)[0], topics=()).metadata.get("material")
    except (ScriptError, jn.JournalError, ValueError, OSError):
        return None


def check_url(url: DeviceUrl) -> None:
    """The URL's options and that its path is a recording a replay can serve (no file is read yet)."""
    path, _, _ = parse_replay_url(url)
    try:
        recording_paths(path)
    except ScriptError as exc:
        raise TransportError(str(exc)) from None


def open_url(url: DeviceUrl) -> ReplayLink:
    """Load the recording a replay:// URL names and serve it in process."""
    path, speed, stall_s = parse_replay_url(url)
    try:
        script = load(path, str(path))
    except ScriptError as exc:
        raise TransportError(str(exc)) from None
    return ReplayLink(url.text, ReplayMock(script, speed), stall_s)
