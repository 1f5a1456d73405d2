"""Byte-stream framing: COBS between 0x00 delimiters, CRC-32, sequence numbers, and a decoder that counts errors.

Each frame goes on the wire as 0x00 COBS(header | payload | crc32) 0x00. The leading delimiter ends any garbage
that came before, so a frame is never lost to line noise that preceded it; empty chunks (00 00) are ignored.
"""

from __future__ import annotations

import struct
import zlib
from collections import Counter
from dataclasses import dataclass
from typing import Any

from cobs import cobs

from protocol.messages import BY_TYPE, CRC_SIZE, HEADER_SIZE, MAX_ENCODED, MAX_PAYLOAD, PayloadError

_HEADER = struct.Struct("<BBH")
_CRC = struct.Struct("<I")
MIN_FRAME = HEADER_SIZE + CRC_SIZE

#: Every error kind the decoder counts, in the order it checks them.
ERROR_KINDS = ("framing", "length", "crc", "unknown_type", "sequence_gap")


class FrameError(ValueError):
    """A frame could not be built (payload too long, bad type or sequence number)."""


@dataclass(frozen=True)
class Frame:
    """One intact frame: its header, payload bytes and the decoded message."""

    type: int
    seq: int
    payload: bytes
    message: Any

    @property
    def name(self) -> str:
        """The message name, e.g. SET_GAIT."""
        return type(self.message).NAME


def encode_frame(msg_type: int, seq: int, payload: bytes) -> bytes:
    """Header + payload + CRC-32, COBS-encoded, between two 0x00 delimiters."""
    if len(payload) > MAX_PAYLOAD:
        raise FrameError(f"payload of {len(payload)} bytes exceeds the maximum of {MAX_PAYLOAD}")
    if not (0 <= msg_type <= 0xFF and 0 <= seq <= 0xFF):
        raise FrameError(f"type {msg_type} and seq {seq} must each fit in one byte")
    body = _HEADER.pack(msg_type, seq, len(payload)) + payload
    return b"\x00" + cobs.encode(body + _CRC.pack(zlib.crc32(body))) + b"\x00"


def encode_message(message: Any, seq: int) -> bytes:
    """Frame a generated message object with the given sequence number."""
    return encode_frame(message.TYPE, seq, message.encode())


class FrameEncoder:
    """Frames messages for one direction, numbering them 0, 1, ... 255, 0, ..."""

    def __init__(self, first_seq: int = 0) -> None:
        self.seq = first_seq & 0xFF

    def encode(self, message: Any) -> bytes:
        """Frame the message with the next sequence number."""
        out = encode_message(message, self.seq)
        self.seq = (self.seq + 1) & 0xFF
        return out


class FrameDecoder:
    """Turns an arbitrary byte stream into intact frames, resynchronising on 0x00 and counting every error.

    `feed` never raises on input bytes: garbage is counted in `errors` (keys in ERROR_KINDS) and skipped.
    A sequence gap is counted and the frame is still delivered; `frames_lost` estimates how many were missed.
    """

    def __init__(self, max_encoded: int = MAX_ENCODED) -> None:
        self.max_encoded = max_encoded
        self.errors: Counter[str] = Counter({k: 0 for k in ERROR_KINDS})
        self.frames = 0
        self.frames_lost = 0
        self.bytes_in = 0
        self._pending = bytearray()
        self._overflow = False
        self._last_seq: int | None = None

    def feed(self, data: bytes) -> list[Frame]:
        """Consume bytes; return the intact frames completed by them, in order."""
        self.bytes_in += len(data)
        out: list[Frame] = []
        chunks = bytes(data).split(b"\x00")
        for i, chunk in enumerate(chunks):
            last = i == len(chunks) - 1
            if not self._overflow:
                self._pending += chunk
                if len(self._pending) > self.max_encoded:
                    self.errors["length"] += 1
                    self._overflow = True
                    self._pending.clear()
            if last:
                break
            if self._overflow:
                self._overflow = False
            elif self._pending:
                frame = self._decode(bytes(self._pending))
                if frame is not None:
                    out.append(frame)
            self._pending.clear()
        return out

    def _decode(self, encoded: bytes) -> Frame | None:
        try:
            raw = cobs.decode(encoded)
        except cobs.DecodeError:
            self.errors["framing"] += 1
            return None
        if len(raw) < MIN_FRAME:
            self.errors["length"] += 1
            return None
        body, crc = raw[:-CRC_SIZE], _CRC.unpack_from(raw, len(raw) - CRC_SIZE)[0]
        if zlib.crc32(body) != crc:
            self.errors["crc"] += 1
            return None
        msg_type, seq, length = _HEADER.unpack_from(body)
        payload = body[HEADER_SIZE:]
        if length != len(payload) or length > MAX_PAYLOAD:
            self.errors["length"] += 1
            return None
        self._track_sequence(seq)
        cls = BY_TYPE.get(msg_type)
        if cls is None:
            self.errors["unknown_type"] += 1
            return None
        try:
            message = cls.decode(payload)
        except PayloadError:
            self.errors["length"] += 1
            return None
        self.frames += 1
        return Frame(msg_type, seq, payload, message)

    def _track_sequence(self, seq: int) -> None:
        if self._last_seq is not None and seq != (self._last_seq + 1) & 0xFF:
            self.errors["sequence_gap"] += 1
            self.frames_lost += (seq - self._last_seq - 1) & 0xFF
        self._last_seq = seq

    def summary(self) -> dict[str, int]:
        """Counts of frames, bytes and each error kind."""
        return {"frames": self.frames, "bytes": self.bytes_in, "frames_lost": self.frames_lost, **self.errors}
