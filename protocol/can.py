"""The CAN mapping of the protocol: 29-bit ids, segmentation of frames into CAN data and counted reassembly.

A CAN message is one protocol frame before COBS (type | seq | payload_len | payload | crc32), cut into segments of
8 (classic) or 64 (FD) bytes; the id carries priority, type, node, last flag, the low bits of seq and the segment
index (protocol/can_defs.py, generated from [can] in the definition). Pure logic: time is passed in.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field

from protocol import can_defs as d
from protocol.messages import CRC_SIZE, HEADER_SIZE, MAX_FRAME, MAX_PAYLOAD

#: every error kind a Reassembler counts
ERROR_KINDS = ("lost", "out_of_order", "integrity", "length", "timeout")
#: valid CAN FD data lengths (DLC 0..15)
FD_LENGTHS = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
MIN_FRAME = HEADER_SIZE + CRC_SIZE
_MAX_BUFFER = MAX_FRAME + d.FD_SEGMENT


class CanMappingError(ValueError):
    """A frame cannot be mapped onto CAN (bad node, too short, too long)."""


@dataclass(frozen=True)
class CanId:
    """The fields of a 29-bit identifier."""

    priority: int
    type: int
    node: int
    last: bool
    msg_seq: int
    index: int


@dataclass(frozen=True)
class CanFrame:
    """One CAN data frame of the mapping: 29-bit id, data bytes, FD or classic."""

    can_id: int
    data: bytes
    fd: bool = False


def priority_of(msg_type: int) -> int:
    """Arbitration priority of a message type (0 wins)."""
    return d.PRIORITIES.get(msg_type, d.DEFAULT_PRIORITY)


def make_id(msg_type: int, node: int, last: bool, msg_seq: int, index: int) -> int:
    """The 29-bit identifier of one segment."""
    if not 0 <= node <= d.MAX_NODE:
        raise CanMappingError(f"node {node} outside 0..{d.MAX_NODE}")
    return (
        (priority_of(msg_type) << d.PRIORITY_SHIFT) | ((msg_type & d.TYPE_MASK) << d.TYPE_SHIFT)
        | (node << d.NODE_SHIFT) | (int(last) << d.LAST_SHIFT) | ((msg_seq & d.MSG_SEQ_MASK) << d.MSG_SEQ_SHIFT)
        | ((index & d.INDEX_MASK) << d.INDEX_SHIFT)
    )


def parse_id(can_id: int) -> CanId:
    """Split a 29-bit identifier into its fields."""
    return CanId(
        priority=(can_id >> d.PRIORITY_SHIFT) & d.PRIORITY_MASK, type=(can_id >> d.TYPE_SHIFT) & d.TYPE_MASK,
        node=(can_id >> d.NODE_SHIFT) & d.NODE_MASK, last=bool((can_id >> d.LAST_SHIFT) & d.LAST_MASK),
        msg_seq=(can_id >> d.MSG_SEQ_SHIFT) & d.MSG_SEQ_MASK, index=(can_id >> d.INDEX_SHIFT) & d.INDEX_MASK,
    )


def is_device_type(msg_type: int) -> bool:
    """Device -> host message ids (0x80..0xBF); the rest travel host -> device."""
    return msg_type >= 0x80


def fd_length(n: int) -> int:
    """Smallest valid CAN FD data length holding n bytes."""
    for length in FD_LENGTHS:
        if length >= n:
            return length
    raise CanMappingError(f"{n} bytes do not fit one CAN FD frame")


def segment(raw: bytes, node: int, fd: bool = False) -> list[CanFrame]:
    """Cut one unstuffed protocol frame into CAN frames for `node` (the last FD frame padded with 0x00)."""
    if len(raw) < MIN_FRAME or len(raw) > MAX_FRAME:
        raise CanMappingError(f"frame of {len(raw)} bytes outside {MIN_FRAME}..{MAX_FRAME}")
    size = d.FD_SEGMENT if fd else d.CLASSIC_SEGMENT
    chunks = [raw[i:i + size] for i in range(0, len(raw), size)]
    out = []
    for index, chunk in enumerate(chunks):
        last = index == len(chunks) - 1
        if fd and last:
            chunk = chunk.ljust(fd_length(len(chunk)), b"\x00")
        out.append(CanFrame(make_id(raw[0], node, last, raw[1], index), bytes(chunk), fd))
    return out


def frame_bytes(msg_type: int, seq: int, payload: bytes) -> bytes:
    """The unstuffed protocol frame type | seq | payload_len | payload | crc32 (what a CAN message carries)."""
    body = struct.pack("<BBH", msg_type, seq, len(payload)) + payload
    return body + struct.pack("<I", zlib.crc32(body))


def segment_message(message: object, seq: int, node: int, fd: bool = False) -> list[CanFrame]:
    """segment() of a generated message object framed with `seq`."""
    return segment(frame_bytes(message.TYPE, seq, message.encode()), node, fd)  # type: ignore[attr-defined]


@dataclass
class Reassembler:
    """Rebuilds the messages of ONE sender (one node, or the host) from its CAN frames, counting every fault.

    A message is delivered only when every segment came in order and its CRC-32, length, type and seq agree; any
    other message is dropped and counted once (`errors`, keys in ERROR_KINDS). A single-frame message never
    disturbs a reassembly in progress, so an ESTOP may overtake a long message. Time (us) is the caller's.
    """

    timeout_us: int = d.TIMEOUT_US
    errors: dict[str, int] = field(default_factory=lambda: dict.fromkeys(ERROR_KINDS, 0))
    frames: int = 0
    messages: int = 0
    _active: bool = False
    _key: tuple[int, int] = (0, 0)      # (type, msg_seq) in progress
    _next: int = 0
    _buf: bytearray = field(default_factory=bytearray)
    _last_us: int = 0
    _skip: tuple[int, int] | None = None

    def _abort(self, kind: str) -> None:
        self.errors[kind] += 1
        self._skip = self._key
        self._active = False

    def poll(self, now_us: int) -> None:
        """Drops (and counts as timeout) a message whose next segment is overdue."""
        if self._active and now_us - self._last_us >= self.timeout_us:
            self._abort("timeout")

    def feed(self, can_id: int, data: bytes, now_us: int) -> bytes | None:
        """One CAN frame; returns the reassembled unstuffed protocol frame when a message completes intact."""
        self.frames += 1
        self.poll(now_us)
        f = parse_id(can_id)
        key = (f.type, f.msg_seq)
        if not data:
            self.errors["length"] += 1
            return None
        if f.index == 0 and f.last:
            return self._finish(f, bytes(data))
        if f.index == 0:
            if self._active:
                self._abort("lost")
            self._active, self._key, self._next, self._skip = True, key, 1, None
            self._buf = bytearray(data)
            self._last_us = now_us
            return None
        if not self._active or key != self._key:
            if self._active:
                self._abort("lost")
            if self._skip != key:
                self.errors["lost"] += 1
                self._skip = key
            if f.last and self._skip == key:
                self._skip = None
            return None
        if f.index != self._next:
            self._abort("out_of_order" if f.index < self._next else "lost")
            return None
        self._buf += data
        self._next += 1
        self._last_us = now_us
        if len(self._buf) > _MAX_BUFFER:
            self._abort("length")
            return None
        if not f.last:
            return None
        self._active = False
        return self._finish(f, bytes(self._buf), last_len=len(data))

    def _finish(self, f: CanId, raw: bytes, last_len: int | None = None) -> bytes | None:
        """Checks a complete message: length (padding only in the last segment, all 0x00), CRC, type, seq."""
        pad_room = len(raw) if last_len is None else last_len
        if len(raw) < MIN_FRAME:
            self.errors["length"] += 1
            return None
        plen = raw[2] | (raw[3] << 8)
        need = MIN_FRAME + plen
        if plen > MAX_PAYLOAD or len(raw) < need or len(raw) - need >= pad_room or any(raw[need:]):
            self.errors["length"] += 1
            return None
        body, crc = raw[:need - CRC_SIZE], raw[need - CRC_SIZE:need]
        if zlib.crc32(body) != int.from_bytes(crc, "little") or raw[0] != f.type \
                or (raw[1] & d.MSG_SEQ_MASK) != f.msg_seq:
            self.errors["integrity"] += 1
            return None
        self.messages += 1
        return raw[:need]
