"""Device client over a byte link: HELLO/INFO, commands with ACK/NACK, lockstep heartbeats, raw tap, frame stream.

Single-threaded on purpose: frames are read only while the caller asks for them (next_received, next_frame,
request), and one HEARTBEAT goes out for every SAMPLES block the caller has *consumed* (taken from the queue),
written before the next command or read so the byte order is fixed by the script, not by how reads happen to split.
Against fin-sim in lockstep this is the pacing contract (firmware/README.md): the simulation runs a few blocks ahead
of the heartbeats it has received and applies commands only at those points, so a host that stops consuming stops
the simulation (backpressure), a host that goes away trips the watchdog in simulated time, and a scripted session
gives the same bytes at any speed. A command is written before the heartbeat that would release the next block,
never after a speculative one. A wall-clock keep-alive (`heartbeat_s`, 100 ms by default for real ports, off for
sim:// where it would make timing depend on the wall clock) feeds a real board's watchdog while the caller waits.

`tap(direction, data, time_ns)` sees every byte written ("tx") and read ("rx") with the host's wall clock, and each
received frame carries the wall time its last chunk arrived (Received.time_ns): what the recorder stores.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

from bench.transport import DeviceUrl, Link, open_link
from protocol.framing import Frame, FrameDecoder, FrameEncoder
from protocol.messages import (
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    GetStatus,
    Heartbeat,
    Hello,
    Info,
    Nack,
    NackReason,
    Samples,
    State,
    Status,
)

Tap = Callable[[str, bytes, int], None]  #: (direction "tx" / "rx", bytes, host wall time in ns)
KEEPALIVE_S = 0.1  #: wall-clock heartbeat period while waiting on a real port


class DeviceError(RuntimeError):
    """The device did not answer as the protocol says."""


class DeviceLost(DeviceError):
    """The link failed (port gone, fin-sim exited) or the device stopped answering."""


class VersionMismatch(DeviceError):
    """The device speaks another protocol major version."""


class NackError(DeviceError):
    """A command was refused: `reason` and `state` are the enum names (e.g. OUT_OF_RANGE, IDLE)."""

    def __init__(self, command: str, nack: Nack) -> None:
        self.command, self.nack = command, nack
        self.reason, self.state = _name(NackReason, nack.reason), _name(State, nack.state)
        super().__init__(f"device refused {command}: {self.reason} (in state {self.state})")


@dataclass(frozen=True)
class Received:
    """A decoded frame and the host wall time (ns) the read that completed it returned."""

    time_ns: int
    frame: Frame

    @property
    def message(self) -> Any:
        return self.frame.message


def _name(enum_cls: Any, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return str(value)


class Device:
    """A fin controller (or fin-sim, or later a replay) behind a link."""

    def __init__(self, link: Link, heartbeat_s: float | None = KEEPALIVE_S, reply_timeout_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic, wall_ns: Callable[[], int] = time.time_ns) -> None:
        self.link = link
        self.heartbeat_s = heartbeat_s
        self.reply_timeout_s = reply_timeout_s
        self.read_timeout_s = 0.02
        self.clock, self.wall_ns = clock, wall_ns
        self.encoder = FrameEncoder()
        self.decoder = FrameDecoder()
        self.info: Info | None = None
        self.tap: Tap | None = None
        self.heartbeats_sent = 0
        self._owed = 0  # heartbeats for consumed SAMPLES blocks, not yet written
        self._inbox: deque[Received] = deque()
        self._t0 = clock()
        self._last_hb = clock()

    @classmethod
    def attach(cls, link: Link, keepalive_s: float | None = KEEPALIVE_S, **kwargs: Any) -> Device:
        """A client on an open link; the wall-clock keep-alive only where the link is not lockstep (Link.lockstep:
        fin-sim, fin-bus nodes)."""
        return cls(link, heartbeat_s=None if link.lockstep else keepalive_s, **kwargs)

    @classmethod
    def open(cls, url: str | DeviceUrl, connect: bool = True, **kwargs: Any) -> Device:
        """Opens the link a URL names (bench.transport) and, by default, says HELLO."""
        link = open_link(url)
        kwargs.setdefault("heartbeat_s", None if link.lockstep else KEEPALIVE_S)
        dev = cls(link, **kwargs)
        if connect:
            try:
                dev.connect()
            except BaseException:
                dev.close()
                raise
        return dev

    def __enter__(self) -> Device:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        try:
            self.link.close()
        except OSError:
            pass

    # ---------------------------------------------------------------- bytes

    def _write(self, data: bytes) -> None:
        try:
            self.link.write(data)
        except (OSError, ValueError) as exc:
            raise DeviceLost(f"write to {getattr(self.link, 'url', 'the device')} failed: {exc}") from exc
        if self.tap is not None:
            self.tap("tx", data, self.wall_ns())

    def _read(self) -> bytes:
        try:
            if self.link.timeout != self.read_timeout_s:  # pyserial reconfigures the port on every change
                self.link.timeout = self.read_timeout_s
            data = self.link.read(max(1, self.link.in_waiting))
            more = self.link.in_waiting if data else 0
            if more:
                data += self.link.read(more)
        except (OSError, ValueError) as exc:
            raise DeviceLost(f"read from {getattr(self.link, 'url', 'the device')} failed: {exc}") from exc
        if data and self.tap is not None:
            self.tap("rx", data, self.wall_ns())
        return data

    # ---------------------------------------------------------------- sending

    def send(self, message: Any) -> int:
        """Frames and writes a message (after the heartbeats owed); returns its sequence number."""
        data = self._owed_heartbeats()
        seq = self.encoder.seq
        self._write(data + self.encoder.encode(message))
        return seq

    def heartbeat(self) -> None:
        """Feeds the watchdog now (and, against fin-sim, lets the simulation run one block further)."""
        self.send(Heartbeat(host_time_ms=self._host_ms()))
        self.heartbeats_sent += 1

    def _host_ms(self) -> int:
        self._last_hb = self.clock()
        return int((self._last_hb - self._t0) * 1000) & 0xFFFFFFFF

    def _owed_heartbeats(self) -> bytes:
        if not self._owed:
            return b""
        ms = self._host_ms()
        data = b"".join(self.encoder.encode(Heartbeat(host_time_ms=ms)) for _ in range(self._owed))
        self.heartbeats_sent += self._owed
        self._owed = 0
        return data

    def flush(self) -> None:
        """Writes the heartbeats owed for consumed blocks now (they otherwise go with the next command or read)."""
        owed = self._owed_heartbeats()
        if owed:
            self._write(owed)

    # ---------------------------------------------------------------- receiving

    def _pump(self) -> list[Received]:
        """Reads what arrives within read_timeout_s (after the heartbeats owed); the keep-alive on real ports."""
        self.flush()
        data = self._read()
        now = self.wall_ns()
        frames = [Received(now, f) for f in self.decoder.feed(data)] if data else []
        if self.heartbeat_s is not None and self.clock() - self._last_hb >= self.heartbeat_s:
            self.heartbeat()
        return frames

    def _consumed(self, r: Received) -> Received:
        if isinstance(r.frame.message, Samples):
            self._owed += 1
        return r

    def next_received(self, timeout: float = 1.0) -> Received | None:
        """The next unsolicited frame with its receive time, or None after `timeout` seconds."""
        deadline = self.clock() + timeout
        while not self._inbox:
            if deadline - self.clock() <= 0:
                return None
            self._inbox.extend(self._pump())
        return self._consumed(self._inbox.popleft())

    def next_frame(self, timeout: float = 1.0) -> Frame | None:
        """The next unsolicited frame (SAMPLES, EVENT, STATUS, SIM_TRUTH, TARE_RESULT...), or None after timeout."""
        r = self.next_received(timeout)
        return None if r is None else r.frame

    def drain(self) -> list[Received]:
        """Takes every frame already queued (read but not yet consumed), without reading more."""
        out = [self._consumed(r) for r in self._inbox]
        self._inbox.clear()
        return out

    def frames(self, timeout: float = 1.0) -> Iterator[Frame]:
        """Frames as they come, until none arrives for `timeout` seconds."""
        while (f := self.next_frame(timeout)) is not None:
            yield f

    def wait_for(self, match: Callable[[Frame], bool], timeout: float = 10.0,
                 keep: list[Frame] | None = None) -> Frame:
        """Reads frames until one matches; the others go to `keep` (if given). DeviceError on timeout."""
        deadline = self.clock() + timeout
        while (left := deadline - self.clock()) > 0:
            f = self.next_frame(left)
            if f is None:
                break
            if match(f):
                return f
            if keep is not None:
                keep.append(f)
        raise DeviceError(f"no matching frame within {timeout:g} s")

    # ---------------------------------------------------------------- requests

    def request(self, message: Any, timeout: float | None = None) -> Ack:
        """Sends a command and waits for its ACK (NackError on NACK); other frames stay queued for next_frame."""
        seq = self.send(message)
        reply = self._wait_reply(lambda m: isinstance(m, Ack | Nack) and m.command == message.TYPE
                                 and m.command_seq == seq, message.NAME, timeout)
        if isinstance(reply, Nack):
            raise NackError(message.NAME, reply)
        return reply

    def status(self, timeout: float | None = None) -> Status:
        """GET_STATUS -> STATUS (the first STATUS read after asking)."""
        self.send(GetStatus())
        return self._wait_reply(lambda m: isinstance(m, Status), "GET_STATUS", timeout)

    def connect(self, timeout: float | None = None) -> Info:
        """HELLO -> INFO; VersionMismatch names both versions when the majors differ."""
        seq = self.send(Hello(protocol_major=PROTOCOL_MAJOR, protocol_minor=PROTOCOL_MINOR))
        reply = self._wait_reply(lambda m: isinstance(m, Info) or (isinstance(m, Nack) and m.command == Hello.TYPE
                                                                   and m.command_seq == seq), "HELLO", timeout)
        if isinstance(reply, Nack):
            if reply.reason == NackReason.VERSION_MISMATCH:
                raise VersionMismatch(f"device refused protocol {PROTOCOL_MAJOR}.{PROTOCOL_MINOR} "
                                      "(VERSION_MISMATCH); update the host or the firmware")
            raise NackError("HELLO", reply)
        if reply.protocol_major != PROTOCOL_MAJOR:
            raise VersionMismatch(f"device speaks protocol {reply.protocol_major}.{reply.protocol_minor}, this host "
                                  f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}; update the host or the firmware")
        self.info = reply
        return reply

    def _wait_reply(self, match: Callable[[Any], bool], what: str, timeout: float | None) -> Any:
        limit = self.reply_timeout_s if timeout is None else timeout
        deadline = self.clock() + limit
        while self.clock() < deadline:
            frames = self._pump()
            for i, r in enumerate(frames):
                if match(r.frame.message):
                    self._inbox.extend(frames[i + 1:])
                    return r.frame.message
                self._inbox.append(r)
        raise DeviceLost(f"no answer to {what} within {limit:g} s; is this a fin controller, and is it powered?")

    def stats(self) -> dict[str, int]:
        """Link error counters (framing, length, crc, unknown_type, sequence_gap), frames and heartbeats."""
        return {**self.decoder.summary(), "heartbeats_sent": self.heartbeats_sent, "queued": len(self._inbox)}
