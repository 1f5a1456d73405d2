"""Fault-injecting link: seeded, reproducible byte faults, stalls, disconnects and device resets around any Link.

Switched on by URL options (DESIGN rule 5), never by special cases elsewhere: `sim://rigid?seed=1&ber=1e-4&drop=1e-3`
wraps fin-sim's pty (bench/transport/sim.py), and `finbench fault-proxy A B --ber ...` (bench/cli_fault_proxy.py)
puts the same faults between two ports. Options (docs/reliability.md):

  ber=P               each bit flips with probability P (both directions unless fault_dir says otherwise)
  drop=P, dup=P       each byte is lost / sent twice with probability P
  stall_every=N       about every N frames from the device (uniform in [N/2, 3N/2]) the link goes quiet ...
  stall_ms=MS         ... for MS wall milliseconds (default 200); nothing is lost, it only arrives late
  disconnect_every=N  about every N frames the port is lost as an unplugged USB port is: reads, writes and
                      in_waiting raise serial.SerialException until the link is reopened from its URL
  reopen_fail=K       after each disconnect the next K opens of the same URL fail (the port not back yet)
  reset_every=N       about every N frames the device restarts (fin-sim relaunched: a new session is needed)
  fault_dir=both|rx|tx  where ber/drop/dup apply (rx: device -> host; tx: host -> device)
  fault_seed=S        the faults' seed (default: the URL's seed); the same seed gives the same faults

Positions are drawn as geometric gaps from numpy PCG64 streams (one per direction and fault), so where a fault
lands depends only on the byte stream and the seed, never on how reads split it. Frames are counted by their closing
COBS delimiter (a 0x00 after a non-zero byte) in the device's clean output. The schedule of a URL (its random
streams and the number of opens still to fail) lives as long as the process: a reopened link continues it, as a
flaky cable would.
"""

from __future__ import annotations

import math
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import serial

from bench.transport.base import Link, TransportError

if TYPE_CHECKING:
    from bench.transport.can_bus import CanBusMux

FRAME_DELIMITER = 0
LOST_PORT_MESSAGE = "device reports readiness to read but returned no data (device disconnected?)"
#: URL option -> parser; kept out of fin-sim's command line by bench/transport/sim.py
FAULT_OPTIONS: dict[str, Callable[[str], float | int | str]] = {
    "ber": float, "drop": float, "dup": float, "stall_every": int, "stall_ms": float, "disconnect_every": int,
    "reopen_fail": int, "reset_every": int, "fault_dir": str, "fault_seed": int,
}


@dataclass(frozen=True)
class FaultSpec:
    """The faults a URL asks for (all off by default)."""

    ber: float = 0.0
    drop: float = 0.0
    dup: float = 0.0
    stall_every: int = 0
    stall_ms: float = 200.0
    disconnect_every: int = 0
    reopen_fail: int = 0
    reset_every: int = 0
    fault_dir: str = "both"
    fault_seed: int = 0

    @property
    def active(self) -> bool:
        """Whether any fault is switched on."""
        return bool(self.ber or self.drop or self.dup or self.stall_every or self.disconnect_every
                    or self.reset_every)


def parse_fault_options(options: dict[str, str], url: str, seed: int = 0) -> FaultSpec:
    """Fault options of a URL -> FaultSpec; one-line TransportError for a bad value. `seed`: the URL's seed."""
    values: dict[str, float | int | str] = {"fault_seed": seed}
    for key, text in options.items():
        try:
            value = FAULT_OPTIONS[key](text)
        except ValueError:
            raise TransportError(f"bad value '{text}' for {key} in {url} "
                                 f"(a{'n integer' if FAULT_OPTIONS[key] is int else ' number'})") from None
        values[key] = value
    spec = FaultSpec(**values)  # type: ignore[arg-type]
    for name in ("ber", "drop", "dup"):
        if not 0.0 <= getattr(spec, name) < 1.0:
            raise TransportError(f"bad {name}={getattr(spec, name)} in {url} (a probability in [0, 1))")
    for name in ("stall_every", "disconnect_every", "reset_every", "reopen_fail", "fault_seed"):
        if getattr(spec, name) < 0:
            raise TransportError(f"bad {name}={getattr(spec, name)} in {url} (>= 0)")
    if not (math.isfinite(spec.stall_ms) and spec.stall_ms >= 0):  # nan refused
        raise TransportError(f"bad stall_ms={spec.stall_ms} in {url} (>= 0)")
    if spec.fault_dir not in ("both", "rx", "tx"):
        raise TransportError(f"bad fault_dir={spec.fault_dir} in {url} (both, rx or tx)")
    return spec


class _Gaps:
    """Distances to the next event of a Bernoulli(p) process over a stream, drawn from one seeded generator."""

    def __init__(self, p: float, rng: np.random.Generator) -> None:
        self.p, self.rng = p, rng
        self.left = self._draw()

    def _draw(self) -> int:
        return int(self.rng.geometric(self.p)) - 1 if self.p > 0 else -1

    def positions(self, n: int) -> list[int]:
        """Event positions within the next n units (then the stream has moved on by n)."""
        out: list[int] = []
        if self.p <= 0:
            return out
        pos = self.left
        while pos < n:
            out.append(pos)
            pos += self._draw() + 1
        self.left = pos - n
        return out


class ByteFaults:
    """Bit errors, dropped and duplicated bytes for one direction; counts what it did in `counts`."""

    def __init__(self, spec: FaultSpec, seed_words: list[int]) -> None:
        streams = np.random.SeedSequence(seed_words).spawn(3)
        self.flips = _Gaps(spec.ber, np.random.Generator(np.random.PCG64(streams[0])))
        self.drops = _Gaps(spec.drop, np.random.Generator(np.random.PCG64(streams[1])))
        self.dups = _Gaps(spec.dup, np.random.Generator(np.random.PCG64(streams[2])))
        self.counts = {"bit_errors": 0, "dropped": 0, "duplicated": 0, "bytes": 0}

    def apply(self, data: bytes) -> bytes:
        """The bytes as the faulty wire delivers them."""
        n = len(data)
        self.counts["bytes"] += n
        if not n:
            return data
        buf = bytearray(data)
        for bit in self.flips.positions(8 * n):
            buf[bit // 8] ^= 1 << (bit % 8)
            self.counts["bit_errors"] += 1
        drops = self.drops.positions(n)
        dups = self.dups.positions(n)
        if not drops and not dups:
            return bytes(buf)
        self.counts["dropped"] += len(drops)
        self.counts["duplicated"] += len(dups)
        repeat = np.ones(n, dtype=np.int64)
        repeat[dups] = 2
        repeat[drops] = 0
        return np.repeat(np.frombuffer(bytes(buf), dtype=np.uint8), repeat).tobytes()


class _Every:
    """Frame counts at which a periodic event fires: uniform in [N/2, 3N/2] apart, seeded."""

    def __init__(self, every: int, rng: np.random.Generator) -> None:
        self.every, self.rng = every, rng
        self.next = self._draw() if every > 0 else -1

    def _draw(self) -> int:
        return int(self.rng.integers(max(1, self.every // 2), self.every + self.every // 2 + 1))

    def due(self, frames: int) -> bool:
        """Whether the event fires at this frame count (then the next one is scheduled)."""
        if self.every <= 0 or frames < self.next:
            return False
        self.next = frames + self._draw()
        return True


@dataclass
class FaultSchedule:
    """The random streams and counters of one URL, shared by every link opened from it in this process."""

    spec: FaultSpec
    rx: ByteFaults = field(init=False)
    tx: ByteFaults = field(init=False)
    counts: dict[str, int] = field(default_factory=lambda: {"frames": 0, "stalls": 0, "disconnects": 0,
                                                              "resets": 0, "reopen_failures": 0})
    opens_to_fail: int = 0

    def __post_init__(self) -> None:
        s = self.spec
        self.rx = ByteFaults(s if s.fault_dir in ("both", "rx") else FaultSpec(), [s.fault_seed, 1])
        self.tx = ByteFaults(s if s.fault_dir in ("both", "tx") else FaultSpec(), [s.fault_seed, 2])
        events = [np.random.Generator(np.random.PCG64(ss))
                  for ss in np.random.SeedSequence([s.fault_seed, 3]).spawn(3)]
        self.stall = _Every(s.stall_every, events[0])
        self.disconnect = _Every(s.disconnect_every, events[1])
        self.reset = _Every(s.reset_every, events[2])

    def summary(self) -> dict[str, int]:
        """Every fault counted so far: rx_* and tx_* byte faults, frames seen, stalls, disconnects, resets."""
        out = dict(self.counts)
        for direction, faults in (("rx", self.rx), ("tx", self.tx)):
            out.update({f"{direction}_{k}": v for k, v in faults.counts.items()})
        return out


_SCHEDULES: dict[str, FaultSchedule] = {}


def schedule_for(url: str, spec: FaultSpec) -> FaultSchedule:
    """The schedule of a URL in this process (created on first use)."""
    sched = _SCHEDULES.get(url)
    if sched is None or sched.spec != spec:
        sched = _SCHEDULES[url] = FaultSchedule(spec)
    return sched


class FaultLink(Link):
    """A Link that passes another link's bytes through a FaultSchedule; `reopen` restarts the device (reset)."""

    def __init__(self, url: str, inner: Link, schedule: FaultSchedule,
                 reopen: Callable[[], Link] | None = None, clock: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.url, self.inner, self.schedule, self.reopen = url, inner, schedule, reopen
        self.clock, self.sleep = clock, sleep
        self._pending = bytearray()
        self._stall_until = 0.0
        self._lost = False
        self._last_byte = FRAME_DELIMITER  #: a frame ends at a 0x00 that follows a non-zero byte

    @property
    def lockstep(self) -> bool:
        return self.inner.lockstep

    @property
    def process(self) -> subprocess.Popen | None:
        """The inner link's process (after a reset: the relaunched one)."""
        return self.inner.process

    @property
    def mux(self) -> CanBusMux | None:
        return self.inner.mux

    @property
    def timeout(self) -> float | None:
        return self.inner.timeout

    @timeout.setter
    def timeout(self, value: float | None) -> None:
        self.inner.timeout = value

    def _check_up(self) -> None:
        if self._lost:
            raise serial.SerialException(LOST_PORT_MESSAGE)

    @property
    def in_waiting(self) -> int:
        self._check_up()
        if self.clock() < self._stall_until:
            return 0
        return len(self._pending) + self.inner.in_waiting

    def read(self, size: int = 1) -> bytes:
        """Up to `size` bytes as the faulty wire delivers them (waits at most `timeout` for the first)."""
        self._check_up()
        wait = self._stall_until - self.clock()
        if wait > 0:
            self.sleep(min(wait, self.inner.timeout or 0.0))
            if self.clock() < self._stall_until:
                return b""
        if not self._pending:
            chunk = self.inner.read(max(size, self.inner.in_waiting))
            self._pending += self._receive(chunk)
        out = bytes(self._pending[:size])
        del self._pending[:size]
        return out

    def _receive(self, chunk: bytes) -> bytes:
        """Applies the frame-counted events (stall, disconnect, reset) and the rx byte faults to a chunk."""
        sched, kept = self.schedule, chunk
        if not chunk:
            return chunk
        arr = np.frombuffer(chunk, dtype=np.uint8)
        before = np.concatenate(([self._last_byte], arr[:-1]))
        self._last_byte = int(arr[-1])
        for cut in np.flatnonzero((arr == FRAME_DELIMITER) & (before != FRAME_DELIMITER)).tolist():
            start = cut + 1
            sched.counts["frames"] += 1
            frames = sched.counts["frames"]
            if sched.stall.due(frames):
                sched.counts["stalls"] += 1
                self._stall_until = self.clock() + sched.spec.stall_ms / 1000.0
            if sched.disconnect.due(frames):
                kept = chunk[:start]
                self._disconnect()
                break
            if sched.reset.due(frames):
                kept = chunk[:start]
                self._reset()
                break
        return sched.rx.apply(kept)

    def _disconnect(self) -> None:
        sched = self.schedule
        sched.counts["disconnects"] += 1
        sched.opens_to_fail = sched.spec.reopen_fail
        self._lost = True
        self.inner.close()

    def _reset(self) -> None:
        self.schedule.counts["resets"] += 1
        if self.reopen is None:
            return
        self.inner.close()
        self.inner = self.reopen()
        self._last_byte = FRAME_DELIMITER

    def write(self, data: bytes) -> int | None:
        """Writes `data` through the tx faults; returns len(data) as a port does (lost bytes are the wire's)."""
        self._check_up()
        self.inner.write(self.schedule.tx.apply(data))
        return len(data)

    def close(self) -> None:
        """Closes the inner link (stops fin-sim); safe to call twice."""
        if not self._lost:
            self._lost = True
            self.inner.close()

    def stats(self) -> dict[str, int]:
        """The faults injected so far on this URL (all links opened from it in this process)."""
        return self.schedule.summary()


def open_with_faults(url: str, spec: FaultSpec, opener: Callable[[], Link]) -> Link:
    """`opener()` wrapped in a FaultLink when `spec` asks for faults (a reset reopens with `opener`)."""
    if not spec.active:
        return opener()
    sched = schedule_for(url, spec)
    if sched.opens_to_fail > 0:
        sched.opens_to_fail -= 1
        sched.counts["reopen_failures"] += 1
        raise TransportError(f"cannot open {url}: port not present (fault injection: reopen_fail)")
    return FaultLink(url, opener(), sched, reopen=opener)
