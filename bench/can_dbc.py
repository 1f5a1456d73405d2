"""A DBC file of the protocol's CAN mapping (`finbench can-export --dbc FILE`), generated from the definition.

DBC describes one frame per identifier and cannot reassemble, so the segmentation is spelled out: for the chosen
node, every message type, every msg_seq (0-7, bits 8-10 of the id) and every segment index gets its own DBC
message `NAME_Q<msg_seq>_S<index>`, and a segment's signals are the header fields (segment 0: msg_type, seq,
payload_len), the payload fields and the CRC-32 that lie wholly inside its bytes. A field split across two
segments (and the strings of INFO) has no signal; CAN tools then show its bytes raw. SAMPLES is described for one
block size (default: the campaign default, 20 samples); the ADC fields carry the nominal scaling of
domain/channels.toml (not a recording's calibration). docs/viewing.md, "CAN tools".
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from domain.channels import BY_FIELD
from protocol import can, can_defs, spec
from protocol.messages import PROTOCOL_MAJOR, PROTOCOL_MINOR

HOST, FIN = "HOST", "FIN"


@dataclass(frozen=True)
class Signal:
    """One DBC signal: little-endian (Intel) bits [start, start + length) of the segment."""

    name: str
    start: int
    length: int
    signed: bool = False
    is_float: bool = False
    factor: float = 1.0
    offset: float = 0.0
    unit: str = ""
    enum: str = ""


def _layout(message: spec.Message, block_samples: int) -> list[tuple[str, spec.Field, int]]:
    """(signal name, field, byte offset in the CAN message) of every payload field, the repeated items too."""
    out: list[tuple[str, spec.Field, int]] = []
    off = 4  # type, seq, payload_len
    for f in message.fields:
        out.append((f.name, f, off))
        off += f.size
    if message.repeated is not None:
        for i in range(block_samples):
            for f in message.repeated.fields:
                out.append((f"s{i}_{f.name}", f, off))
                off += f.size
    return out


def _scaling(f: spec.Field) -> tuple[float, float, str]:
    ch = BY_FIELD.get(f.name)
    if ch is not None:
        return ch.per_count, -ch.zero_counts * ch.per_count, ch.unit
    if f.name in ("cmd_stroke", "cmd_pitch"):
        return 0.01, 0.0, "deg"
    return 1.0, 0.0, f.unit


def segments(message: spec.Message, block_samples: int = 20, fd: bool = False) -> list[tuple[int, list[Signal]]]:
    """(data length, signals) of each segment of one message."""
    fields = _layout(message, block_samples)
    total = 4 + sum(f.size for _, f, _ in fields) + 4
    size = can_defs.FD_SEGMENT if fd else can_defs.CLASSIC_SEGMENT
    out = []
    for k in range(math.ceil(total / size)):
        lo, hi = k * size, min(total, (k + 1) * size)
        sigs: list[Signal] = []
        if k == 0:
            sigs += [Signal("msg_type", 0, 8), Signal("seq", 8, 8), Signal("payload_len", 16, 16)]
        for name, f, off in fields:
            if f.is_string or off < lo or off + f.size > hi:
                continue
            kind = f.type
            factor, offset, unit = _scaling(f)
            sigs.append(Signal(name, (off - lo) * 8, f.size * 8, kind.startswith("i"), kind == "f32", factor, offset,
                               unit, f.enum))
        crc = total - 4
        if lo <= crc and crc + 4 <= hi:
            sigs.append(Signal("crc32", (crc - lo) * 8, 32))
        length = hi - lo if not fd or hi < total else can.fd_length(hi - lo)
        out.append((length, sigs))
    return out


def _g(x: float) -> str:
    return f"{x:.17g}"


def generate(node: int = 1, block_samples: int = 20, fd: bool = False) -> str:
    """The DBC text for fin node `node`."""
    d = spec.load()
    lines = [f'VERSION "finbench protocol {PROTOCOL_MAJOR}.{PROTOCOL_MINOR} CAN mapping, node {node}"', "",
             "NS_ :", "\tCM_", "\tBA_DEF_", "\tBA_", "\tVAL_", "\tSIG_VALTYPE_", "", "BS_:", "",
             f"BU_: {HOST} {FIN}", ""]
    floats: list[str] = []
    values: list[str] = []
    comments = [f'CM_ "finbench: the protocol frame (type|seq|payload_len|payload|crc32) cut into '
                f'{"64" if fd else "8"}-byte segments; id = priority<<26 | type<<18 | node<<12 | last<<11 | '
                'msg_seq<<8 | index; one DBC message per (type, msg_seq, index). Reassemble with finbench or '
                'protocol/can.py.";']
    attrs = []
    for m in d.messages.values():
        sender, receiver = (FIN, HOST) if m.direction == "device" else (HOST, FIN)
        segs = segments(m, block_samples, fd)
        for q in range(8):
            for k, (length, sigs) in enumerate(segs):
                frame_id = can.make_id(m.id, node, k == len(segs) - 1, q, k) | 0x80000000
                name = f"{m.name}_Q{q}_S{k}"
                lines.append(f"BO_ {frame_id} {name}: {length} {sender}")
                for s in sigs:
                    sign = "-" if s.signed else "+"
                    lines.append(f' SG_ {s.name} : {s.start}|{s.length}@1{sign} ({_g(s.factor)},{_g(s.offset)}) '
                                 f'[0|0] "{s.unit}" {receiver}')
                    if s.is_float:
                        floats.append(f"SIG_VALTYPE_ {frame_id} {s.name} : 1;")
                    if s.enum and s.enum in d.enums and not d.enums[s.enum].bitmask:
                        pairs = " ".join(f'{v} "{k2}"' for k2, v in sorted(d.enums[s.enum].values.items(),
                                                                            key=lambda kv: kv[1]))
                        values.append(f"VAL_ {frame_id} {s.name} {pairs} ;")
                lines.append("")
                if fd:
                    attrs.append(f'BA_ "VFrameFormat" BO_ {frame_id} 15;')
    head = ['BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","reserved","reserved","reserved",'
            '"reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved","reserved",'
            '"StandardCAN_FD","ExtendedCAN_FD";', 'BA_DEF_ "BusType" STRING ;',
            'BA_DEF_DEF_ "VFrameFormat" "ExtendedCAN";', f'BA_DEF_DEF_ "BusType" "{"CAN FD" if fd else "CAN"}";']
    return "\n".join(lines + comments + head + attrs + values + floats) + "\n"
