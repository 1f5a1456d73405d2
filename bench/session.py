"""The runner's device session over a byte link: HELLO/INFO, commands with ACK/NACK, lockstep heartbeats, raw tap."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

from protocol.framing import FrameDecoder, FrameEncoder
from protocol.messages import (
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    Heartbeat,
    Hello,
    Info,
    Nack,
    NackReason,
    Samples,
    State,
)

Tap = Callable[[str, bytes, int], None]  #: (direction "tx"/"rx", bytes, host time ns)


class Link(Protocol):
    """A byte pipe to a device (what bench.transport opens for a URL)."""

    def write(self, data: bytes) -> Any: ...
    def read(self, size: int) -> bytes: ...
    def close(self) -> None: ...


class DeviceLost(ConnectionError):
    """The link failed (port gone, process exited) or the device stopped answering."""


class DeviceRefused(RuntimeError):
    """The device answered a command with NACK."""

    def __init__(self, command: str, nack: Nack) -> None:
        self.nack = nack
        reason, state = _enum_name(NackReason, nack.reason), _enum_name(State, nack.state)
        super().__init__(f"device refused {command}: {reason} (device state {state})")


@dataclass
class Received:
    """A decoded device message and the host time (ns, wall clock) its bytes arrived."""

    time_ns: int
    message: Any


class Session:
    """Frames commands, decodes replies, and keeps the device's heartbeat lease fed.

    Lockstep pacing (fin-sim): the simulation runs only up to the last HEARTBEAT plus a lease, so a HEARTBEAT
    follows every SAMPLES block consumed, and one goes out at least every `heartbeat_s` of wall time.
    """

    def __init__(self, link: Link, heartbeat_s: float = 0.05, reply_timeout_s: float = 5.0,
                 wall_ns: Callable[[], int] = time.time_ns, mono: Callable[[], float] = time.monotonic) -> None:
        self.link = link
        self.encoder = FrameEncoder()
        self.decoder = FrameDecoder()
        self.heartbeat_s = heartbeat_s
        self.reply_timeout_s = reply_timeout_s
        self.wall_ns, self.mono = wall_ns, mono
        self.tap: Tap | None = None
        self.info: Info | None = None
        self._last_hb = -1e9
        self._t0 = mono()
        self._pending: list[Received] = []

    # ------------------------------------------------------------------ bytes

    def send(self, message: Any) -> int:
        """Frame and write a message; return the sequence number it went with."""
        seq = self.encoder.seq
        data = self.encoder.encode(message)
        try:
            self.link.write(data)
        except (OSError, ValueError) as exc:
            raise DeviceLost(f"write failed: {exc}") from exc
        if self.tap is not None:
            self.tap("tx", data, self.wall_ns())
        return seq

    def heartbeat(self, count: int = 1) -> None:
        """Feed the device's watchdog; against fin-sim each HEARTBEAT is one more block of simulation credit."""
        ms = int((self.mono() - self._t0) * 1000) & 0xFFFFFFFF
        data = b"".join(self.encoder.encode(Heartbeat(host_time_ms=ms)) for _ in range(count))
        try:
            self.link.write(data)
        except (OSError, ValueError) as exc:
            raise DeviceLost(f"write failed: {exc}") from exc
        if self.tap is not None:
            self.tap("tx", data, self.wall_ns())
        self._last_hb = self.mono()

    def pump(self) -> list[Received]:
        """Read what has arrived (waiting at most the link's read timeout); heartbeat as pacing needs."""
        if self._pending:
            out, self._pending = self._pending, []
            return out
        try:
            data = read_available(self.link)
        except (OSError, ValueError) as exc:
            raise DeviceLost(f"read failed: {exc}") from exc
        now = self.wall_ns()
        out = []
        if data:
            if self.tap is not None:
                self.tap("rx", data, now)
            for frame in self.decoder.feed(data):
                out.append(Received(now, frame.message))
        blocks = sum(isinstance(r.message, Samples) for r in out)
        if blocks or self.mono() - self._last_hb >= self.heartbeat_s:
            self.heartbeat(max(blocks, 1))
        return out

    # ------------------------------------------------------------------ requests

    def command(self, message: Any, on_message: Callable[[Received], None]) -> Ack:
        """Send a command and wait for its ACK; other messages go to `on_message` meanwhile."""
        seq = self.send(message)
        deadline = self.mono() + self.reply_timeout_s
        while self.mono() < deadline:
            for r in self.pump():
                m = r.message
                if isinstance(m, Ack | Nack) and m.command == message.TYPE and m.command_seq == seq:
                    if isinstance(m, Nack):
                        raise DeviceRefused(message.NAME, m)
                    return m
                on_message(r)
        raise DeviceLost(f"no ACK to {message.NAME} within {self.reply_timeout_s:g} s")

    def hello(self, on_message: Callable[[Received], None] | None = None) -> Info:
        """Open the session; raise DeviceRefused on a version mismatch."""
        seq = self.send(Hello(protocol_major=PROTOCOL_MAJOR, protocol_minor=PROTOCOL_MINOR))
        deadline = self.mono() + self.reply_timeout_s
        while self.mono() < deadline:
            for r in self.pump():
                if isinstance(r.message, Info):
                    if r.message.protocol_major != PROTOCOL_MAJOR:
                        raise DeviceRefused("HELLO", Nack(command=Hello.TYPE, command_seq=seq,
                                                          reason=NackReason.VERSION_MISMATCH, state=0))
                    self.info = r.message
                    return r.message
                if isinstance(r.message, Nack) and r.message.command == Hello.TYPE:
                    raise DeviceRefused("HELLO", r.message)
                if on_message is not None:
                    on_message(r)
        raise DeviceLost(f"no INFO answer to HELLO within {self.reply_timeout_s:g} s; is this a fin controller?")

    def close(self) -> None:
        try:
            self.link.close()
        except OSError:
            pass


def read_available(link: Any) -> bytes:
    """Bytes that have arrived, waiting at most the link's timeout for the first (pyserial-style links)."""
    if not hasattr(link, "in_waiting"):
        return bytes(link.read(65536))
    data = link.read(max(1, link.in_waiting))
    if data:
        more = link.in_waiting
        if more:
            data += link.read(more)
    return bytes(data)


def _enum_name(enum_cls: Any, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return str(value)
