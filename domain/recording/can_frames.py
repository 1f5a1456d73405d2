"""The raw CAN frames channel of a recording (/can/frames, protobuf finbench.can.CanFrame): write and read."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema

TOPIC = "/can/frames"


@dataclass(frozen=True)
class CapturedFrame:
    """One CAN frame seen on the bus: wall time (s), direction ('rx' from a node, 'tx' from this host), id, data."""

    timestamp: float
    direction: str
    can_id: int
    data: bytes
    fd: bool

_F = descriptor_pb2.FieldDescriptorProto
_FIELDS = [("timestamp_ns", _F.TYPE_UINT64), ("direction", _F.TYPE_STRING), ("can_id", _F.TYPE_UINT32),
           ("data", _F.TYPE_BYTES), ("fd", _F.TYPE_BOOL), ("extended", _F.TYPE_BOOL)]


def _build() -> Any:
    fdp = descriptor_pb2.FileDescriptorProto(name="finbench_can.proto", package="finbench.can", syntax="proto3")
    msg = fdp.message_type.add(name="CanFrame")
    for number, (name, kind) in enumerate(_FIELDS, 1):
        msg.field.add(name=name, number=number, type=kind, label=_F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName("finbench.can.CanFrame"))


CanFrame = _build()


def register(writer: McapWriter) -> int:
    """Registers the schema and the /can/frames channel on an open MCAP writer; returns the channel id."""
    return writer.register_channel(TOPIC, "protobuf", register_schema(writer, CanFrame))


def encode(frame: CapturedFrame) -> bytes:
    """One captured frame as the channel's protobuf bytes."""
    return CanFrame(timestamp_ns=int(frame.timestamp * 1e9), direction=frame.direction, can_id=frame.can_id,
                    data=frame.data, fd=frame.fd, extended=True).SerializeToString()


def write_capture(fh: BinaryIO, frames: list[CapturedFrame]) -> None:
    """A stand-alone MCAP file holding only /can/frames (a bus capture outside a gait recording)."""
    w = McapWriter(fh)
    w.start(profile="", library="finbench")
    channel = register(w)
    for seq, frame in enumerate(frames):
        t = int(frame.timestamp * 1e9)
        w.add_message(channel, t, encode(frame), t, seq)
    w.finish()


def read_can_frames(path: str | Path) -> list[CapturedFrame]:
    """Every /can/frames message of an MCAP file, in log-time order."""
    out = []
    with open(path, "rb") as fh:
        for _schema, _channel, message in make_reader(fh).iter_messages(topics=[TOPIC]):
            f = CanFrame.FromString(message.data)
            out.append(CapturedFrame(f.timestamp_ns / 1e9, f.direction, f.can_id, bytes(f.data), f.fd))
    return out
