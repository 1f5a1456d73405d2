"""can://INTERFACE/CHANNEL?node=N[&fd=1][&bitrate=B]: a fin controller on a CAN bus, as a byte link.

INTERFACE is a python-can interface: slcan (a USB-CAN adapter or fin-bus's pty: can://slcan//dev/pts/3?node=1),
socketcan on the vehicle (can://socketcan/can0?node=2), virtual in tests. The link has the serial link's face:
bytes written are protocol frames, un-stuffed and segmented onto CAN for node N; node N's reassembled messages are
re-stuffed into the bytes read. Links to several nodes on one channel share one bus (bench.transport.can_bus).
"""

from __future__ import annotations

import os
import time

from cobs import cobs

from bench.transport.base import Link, TransportError
from bench.transport.can_bus import INTERFACES, CanBusMux, acquire, release
from bench.transport.url import DeviceUrl
from protocol import can_defs
from protocol.can import MIN_FRAME, CanMappingError

OPTIONS = ("node", "fd", "bitrate")
NEUTRAL_OPTIONS = frozenset({"bitrate"})  #: the bus speed changes no data; the node is the device


def parse_can_url(url: str | DeviceUrl) -> tuple[str, str, int, bool, int | None]:
    """can://INTERFACE/CHANNEL?node=N&fd=0|1&bitrate=B -> (interface, channel, node, fd, bitrate)."""
    url = DeviceUrl.parse(url)
    interface, _, channel = url.target.partition("/")
    if interface not in INTERFACES:
        raise TransportError(f"unknown CAN interface '{interface}' in {url} (valid: {', '.join(INTERFACES)})")
    if interface == "slcan" and channel and not channel.startswith("/") and os.path.exists("/" + channel):
        channel = "/" + channel
    if not channel:
        raise TransportError(f"no CAN channel in {url} (e.g. can://slcan//dev/ttyACM0?node=1)")
    opts = dict(url.options)
    unknown = set(opts) - set(OPTIONS)
    if unknown:
        raise TransportError(f"unknown option '{sorted(unknown)[0]}' in {url} (valid: {', '.join(OPTIONS)})")
    try:
        node = int(opts["node"])
        bitrate = int(opts["bitrate"]) if "bitrate" in opts else None
    except (KeyError, ValueError):
        raise TransportError(f"{url} needs node=1..{can_defs.MAX_NODE} (and a numeric bitrate, if any)") from None
    if not 1 <= node <= can_defs.MAX_NODE:
        raise TransportError(f"node {node} in {url} outside 1..{can_defs.MAX_NODE}")
    return interface, channel, node, opts.get("fd", "0") in ("1", "true", "yes"), bitrate


class CanLink(Link):
    """The byte link of one fin node on a shared CAN bus (read/write/in_waiting/timeout/close, as SerialLink)."""

    def __init__(self, url: str, mux: CanBusMux, node: int, timeout: float | None = 0.1) -> None:
        self.url = url
        self._mux = mux
        self.node = node
        self.timeout = timeout
        self.inbox = mux.inbox(node)
        self._lockstep = channel_is_simulated(mux.key[1])
        self._pending = bytearray()  # host bytes not yet ended by 0x00
        self.frames_sent = 0
        self.chunks_dropped = 0
        self._closed = False

    @property
    def lockstep(self) -> bool:
        """A node of the simulated bus (fin-bus) paces in lockstep like sim://: no wall-clock keep-alives."""
        return self._lockstep

    @property
    def mux(self) -> CanBusMux:
        """The shared bus this node's link is on."""
        return self._mux

    @property
    def in_waiting(self) -> int:
        return len(self.inbox.buffer)

    def read(self, size: int = 1) -> bytes:
        """Up to size bytes; waits at most `timeout` seconds for the first one."""
        deadline = None if self.timeout is None else time.monotonic() + self.timeout
        with self.inbox.cond:
            while not self.inbox.buffer:
                left = None if deadline is None else deadline - time.monotonic()
                if left is not None and left <= 0:
                    return b""
                self.inbox.cond.wait(left)
            out = bytes(self.inbox.buffer[:size])
            del self.inbox.buffer[:size]
            return out

    def write(self, data: bytes) -> int:
        """Protocol bytes from the host: each complete 0x00-delimited frame goes onto CAN for this node."""
        if self._closed:
            raise TransportError(f"{self.url} is closed")
        self._pending += data
        *chunks, rest = bytes(self._pending).split(b"\x00")
        self._pending = bytearray(rest)
        for chunk in chunks:
            if not chunk:
                continue
            try:
                raw = cobs.decode(chunk)
                if len(raw) < MIN_FRAME:
                    raise CanMappingError("short")
                self.frames_sent += self.mux.send_raw(raw, self.node)
            except (cobs.DecodeError, CanMappingError):
                self.chunks_dropped += 1  # not a frame: on a serial line the device would count it too
        return len(data)

    def close(self) -> None:
        """Leaves the shared bus (the last link closes it)."""
        if not self._closed:
            self._closed = True
            release(self.mux)


def channel_is_simulated(channel: str) -> bool:
    """Whether a CAN channel is the slcan pty of a fin-bus started in this process."""
    from bench.transport.can_sim import SIMULATED_PORTS

    return channel in SIMULATED_PORTS


def open_url(url: DeviceUrl) -> CanLink:
    """Open (or join) the bus a can:// URL names and return node N's link."""
    interface, channel, node, fd, bitrate = parse_can_url(url)
    try:
        mux = acquire(interface, channel, fd, bitrate)
    except Exception as exc:  # python-can raises several types (CanError, OSError, ValueError, serial errors)
        raise TransportError(f"cannot open CAN {interface} channel {channel}: {exc}") from None
    return CanLink(url.text, mux, node)
