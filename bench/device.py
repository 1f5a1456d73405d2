"""Device client over a byte link: HELLO/INFO, commands with ACK/NACK, heartbeats, and the incoming frame stream.

Single-threaded on purpose: frames are read only while the caller asks for them (next_frame, frames, request), and
one HEARTBEAT goes out for every SAMPLES block the caller has *consumed* (taken from next_frame), written before the
next command or read so the byte order is fixed by the script, not by how reads happen to split.
Against fin-sim in lockstep this is the pacing contract (firmware/README.md): the simulation runs a few blocks ahead
of the heartbeats it has received and applies commands only at those points, so a host that stops consuming stops
the simulation (backpressure), a host that goes away trips the watchdog in simulated time, and a scripted session
gives the same bytes at any speed. A wall-clock keep-alive (`heartbeat_s`, on by default for real ports, off for
sim:// where it would make timing depend on the wall clock) feeds the watchdog while the caller waits.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterator
from typing import Any

from bench.transport import Link, open_link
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


class DeviceError(RuntimeError):
    """The device did not answer as the protocol says (timeout, closed link)."""


class VersionMismatch(DeviceError):
    """The device speaks another protocol major version."""


class NackError(DeviceError):
    """A command was refused: `reason` and `state` are the enum names (e.g. OUT_OF_RANGE, IDLE)."""

    def __init__(self, command: str, nack: Nack) -> None:
        self.command, self.nack = command, nack
        self.reason, self.state = _name(NackReason, nack.reason), _name(State, nack.state)
        super().__init__(f"device refused {command}: {self.reason} (in state {self.state})")


def _name(enum_cls: Any, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return str(value)


class Device:
    """A fin controller (or fin-sim, or later a replay) behind a link."""

    def __init__(self, link: Link, heartbeat_s: float | None = 0.1, reply_timeout_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.link = link
        self.heartbeat_s = heartbeat_s
        self.reply_timeout_s = reply_timeout_s
        self.read_timeout_s = 0.02
        self.clock = clock
        self.encoder = FrameEncoder()
        self.decoder = FrameDecoder()
        self.info: Info | None = None
        self.heartbeats_sent = 0
        self._owed = 0  # heartbeats for consumed SAMPLES blocks, not yet written
        self._inbox: deque[Frame] = deque()
        self._t0 = clock()
        self._last_hb = clock()

    @classmethod
    def open(cls, url: str, connect: bool = True, **kwargs: Any) -> Device:
        """Opens the link a URL names (bench.transport) and, by default, says HELLO."""
        if url.startswith("sim://"):
            kwargs.setdefault("heartbeat_s", None)
        dev = cls(open_link(url), **kwargs)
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
        self.link.close()

    # ---------------------------------------------------------------- sending

    def send(self, message: Any) -> int:
        """Frames and writes a message (after the heartbeats owed); returns its sequence number."""
        data = self._owed_heartbeats()
        seq = self.encoder.seq
        self.link.write(data + self.encoder.encode(message))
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

    def _consumed(self, frame: Frame) -> Frame:
        if isinstance(frame.message, Samples):
            self._owed += 1
        return frame

    # ---------------------------------------------------------------- receiving

    def _pump(self) -> list[Frame]:
        """Reads what arrives within read_timeout_s; one heartbeat per SAMPLES block, and one on the wall timer."""
        owed = self._owed_heartbeats()
        if owed:
            self.link.write(owed)
        if self.link.timeout != self.read_timeout_s:  # pyserial reconfigures the port on every change
            self.link.timeout = self.read_timeout_s
        data = self.link.read(max(1, self.link.in_waiting))
        more = self.link.in_waiting
        if data and more:
            data += self.link.read(more)
        frames = self.decoder.feed(data) if data else []
        if self.heartbeat_s is not None and self.clock() - self._last_hb >= self.heartbeat_s:
            self.heartbeat()
        return frames

    def next_frame(self, timeout: float = 1.0) -> Frame | None:
        """The next unsolicited frame (SAMPLES, EVENT, STATUS, SIM_TRUTH, TARE_RESULT...), or None after timeout."""
        deadline = self.clock() + timeout
        while not self._inbox:
            left = deadline - self.clock()
            if left <= 0:
                return None
            self._inbox.extend(self._pump())
        return self._consumed(self._inbox.popleft())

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
        """GET_STATUS -> STATUS."""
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
        deadline = self.clock() + (self.reply_timeout_s if timeout is None else timeout)
        while self.clock() < deadline:
            frames = self._pump()
            for i, f in enumerate(frames):
                if match(f.message):
                    self._inbox.extend(frames[i + 1:])
                    return f.message
                self._inbox.append(f)
        raise DeviceError(f"no answer to {what} within {self.reply_timeout_s if timeout is None else timeout:g} s")

    def stats(self) -> dict[str, int]:
        """Link error counters (framing, length, crc, unknown_type, sequence_gap), frames and heartbeats."""
        return {**self.decoder.summary(), "heartbeats_sent": self.heartbeats_sent, "queued": len(self._inbox)}

    def flush(self) -> None:
        """Writes the heartbeats owed for consumed blocks now (they otherwise go with the next command or read)."""
        owed = self._owed_heartbeats()
        if owed:
            self.link.write(owed)
