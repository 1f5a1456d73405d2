"""One python-can bus shared by several fin nodes: CAN frames <-> protocol frames per node, and raw-frame capture."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import can
from cobs import cobs

from domain.recording.can_frames import CapturedFrame
from protocol import can as pcan

#: python-can interfaces a can:// URL may name (others are refused by name)
INTERFACES = ("slcan", "socketcan", "virtual")


def to_message(frame: CapturedFrame) -> can.Message:
    """A captured frame as a python-can Message (for python-can's BLF / ASC writers)."""
    return can.Message(timestamp=frame.timestamp, arbitration_id=frame.can_id, is_extended_id=True,
                       data=frame.data, is_fd=frame.fd, bitrate_switch=frame.fd, is_rx=frame.direction == "rx",
                       channel=0)


#: the host's wait for a message's next segment. The protocol's 50 ms (pcan TIMEOUT_US) is the device's, whose
#: clock runs with its bus; here the time is when the Notifier thread got to the frame, so a host thread descheduled
#: for longer (a loaded 2-core CI machine) would drop an intact message as timed out. A segment really lost is caught
#: without a clock (the next segment's index, or the next message's first segment: Reassembler "lost").
HOST_SEGMENT_TIMEOUT_US = 2_000_000


class NodeInbox:
    """Bytes re-framed from one node's reassembled messages, waiting for the link's reader."""

    def __init__(self) -> None:
        self.buffer = bytearray()
        self.cond = threading.Condition()
        self.reassembler = pcan.Reassembler(timeout_us=HOST_SEGMENT_TIMEOUT_US)


class CanBusMux(can.Listener):
    """A python-can bus and a Notifier thread; routes each node's frames to its inbox, sends segmented frames."""

    def __init__(self, interface: str, channel: str, fd: bool = False, bitrate: int | None = None,
                 **bus_kwargs: Any) -> None:
        kwargs: dict[str, Any] = dict(bus_kwargs)
        if interface == "slcan":
            kwargs.setdefault("sleep_after_open", 0)
            kwargs.setdefault("bitrate", bitrate or pcan.d.BITRATE)
        elif interface == "socketcan":
            kwargs["fd"] = fd
        elif bitrate is not None:
            kwargs["bitrate"] = bitrate
        self.key = (interface, channel)
        self.fd = fd
        self.bus = can.Bus(interface=interface, channel=channel, **kwargs)
        self.inboxes: dict[int, NodeInbox] = {}
        self.captures: list[Callable[[CapturedFrame], None]] = []
        self.ignored = 0
        self._send_lock = threading.Lock()
        self._inbox_lock = threading.Lock()
        self.users = 0
        self.notifier = can.Notifier(self.bus, [self], timeout=0.05)

    def inbox(self, node: int) -> NodeInbox:
        """The inbox of a node (created on first use)."""
        with self._inbox_lock:
            return self.inboxes.setdefault(node, NodeInbox())

    def on_message_received(self, msg: can.Message) -> None:
        """Notifier thread: one received frame -> its node's reassembler -> re-framed bytes in the inbox."""
        if not msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
            self.ignored += 1
            return
        data = bytes(msg.data)
        self._capture(CapturedFrame(msg.timestamp or time.time(), "rx", msg.arbitration_id, data, msg.is_fd))
        fid = pcan.parse_id(msg.arbitration_id)
        if not pcan.is_device_type(fid.type) or fid.node not in self.inboxes:
            self.ignored += 1
            return
        box = self.inboxes[fid.node]
        raw = box.reassembler.feed(msg.arbitration_id, data, time.monotonic_ns() // 1000)
        if raw is None:
            return
        with box.cond:
            box.buffer += b"\x00" + cobs.encode(raw) + b"\x00"
            box.cond.notify_all()

    def _capture(self, frame: CapturedFrame) -> None:
        for fn in list(self.captures):
            fn(frame)

    def send_raw(self, raw: bytes, node: int) -> int:
        """Segments one unstuffed protocol frame for `node` (0: every node) and sends it; returns frames sent."""
        frames = pcan.segment(raw, node, self.fd)
        with self._send_lock:
            for f in frames:
                self.bus.send(can.Message(arbitration_id=f.can_id, data=f.data, is_extended_id=True, is_fd=f.fd,
                                          bitrate_switch=f.fd))
                self._capture(CapturedFrame(time.time(), "tx", f.can_id, f.data, f.fd))
        return len(frames)

    def send_message(self, message: Any, seq: int, node: int) -> int:
        """Frames a generated message with `seq` and sends it to `node` (0 broadcasts, e.g. ESTOP to every fin)."""
        return self.send_raw(pcan.frame_bytes(message.TYPE, seq, message.encode()), node)

    def shutdown(self) -> None:
        """Stops the Notifier and closes the bus."""
        self.notifier.stop()
        self.bus.shutdown()


_MUXES: dict[tuple[str, str], CanBusMux] = {}
_REGISTRY_LOCK = threading.Lock()


def acquire(interface: str, channel: str, fd: bool = False, bitrate: int | None = None) -> CanBusMux:
    """The shared bus for (interface, channel), opened on first use; pair every call with release()."""
    with _REGISTRY_LOCK:
        mux = _MUXES.get((interface, channel))
        if mux is None:
            mux = _MUXES[(interface, channel)] = CanBusMux(interface, channel, fd, bitrate)
        mux.users += 1
        return mux


def release(mux: CanBusMux) -> None:
    """Drops one user; the last one shuts the bus down."""
    with _REGISTRY_LOCK:
        mux.users -= 1
        if mux.users <= 0:
            _MUXES.pop(mux.key, None)
            mux.shutdown()
