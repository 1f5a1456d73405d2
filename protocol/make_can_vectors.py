"""Writes protocol/vectors/can.json: CAN ids and data of segmented frames, and faulty frame sequences with the
deliveries and error counts they must produce (read by tests/protocol/test_can.py and firmware/tests/test_can.c).

Run by hand when the mapping changes (`python -m protocol.make_can_vectors`) and review the diff.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from protocol import can
from protocol import messages as m
from protocol.make_vectors import _samples

OUT = Path(__file__).with_name("vectors") / "can.json"


def _raw(message: Any, seq: int) -> bytes:
    return can.frame_bytes(message.TYPE, seq, message.encode())


def _frames_json(frames: list[can.CanFrame], t_us: int = 0, step_us: int = 100) -> list[dict[str, Any]]:
    return [{"id": f.can_id, "data_hex": f.data.hex(), "t_us": t_us + i * step_us} for i, f in enumerate(frames)]


def valid_vectors() -> list[dict[str, Any]]:
    """Messages of every size class, each segmented for classic CAN and CAN FD."""
    cases = [
        ("estop", m.Estop(), 7, 1), ("heartbeat", m.Heartbeat(123456), 200, 2), ("ack", m.Ack(2, 17), 9, 3),
        ("set_gait", m.SetGait(1.5, 32.5, 25.0, -22.5, 10, m.Direction.FORWARD), 255, 63),
        ("samples_40", m.Samples(1000, 1_000_000, 1000, _samples(40, 5)), 41, 1),
        ("samples_3", m.Samples(7, 77, 1000, _samples(3, 6)), 12, 5),
        ("status", m.Status(m.State.FAULT, 2, 123, 0), 1, 2),
    ]
    out = []
    for name, message, seq, node in cases:
        raw = _raw(message, seq)
        for fd in (False, True):
            out.append({
                "name": f"{name}_{'fd' if fd else 'classic'}", "type": message.NAME, "node": node, "fd": fd,
                "frame_hex": raw.hex(),
                "frames": [{"id": f.can_id, "data_hex": f.data.hex()} for f in can.segment(raw, node, fd)],
            })
    return out


def _seq(name: str, doc: str, frames: list[dict[str, Any]], end_us: int | None = None) -> dict[str, Any]:
    r = can.Reassembler()
    delivered = []
    for f in frames:
        raw = r.feed(f["id"], bytes.fromhex(f["data_hex"]), f["t_us"])
        if raw is not None:
            delivered.append(raw.hex())
    if end_us is not None:
        r.poll(end_us)
    return {"name": name, "doc": doc, "timeout_us": r.timeout_us, "frames": frames, "end_us": end_us,
            "delivered": delivered, "errors": dict(r.errors), "messages": r.messages}


def fault_vectors() -> list[dict[str, Any]]:
    """Sequences of one sender's frames with faults; every expected result comes from protocol.can (reviewed)."""
    big = can.segment_message(m.Samples(1000, 1_000_000, 1000, _samples(40, 7)), 4, 1)
    big2 = can.segment_message(m.Samples(1040, 1_040_000, 1000, _samples(40, 8)), 5, 1)
    ack = can.segment_message(m.Ack(3, 9), 6, 1)
    estop = can.segment_message(m.Estop(), 9, 0)
    fd = can.segment_message(m.Samples(7, 77, 1000, _samples(3, 6)), 2, 1, fd=True)

    def flip(f: can.CanFrame, i: int) -> can.CanFrame:
        data = bytearray(f.data)
        data[i] ^= 0x10
        return can.CanFrame(f.can_id, bytes(data), f.fd)

    def retype(f: can.CanFrame) -> can.CanFrame:
        return can.CanFrame(f.can_id ^ (0x01 << 18), f.data, f.fd)

    s = _frames_json
    return [
        _seq("intact_then_ack", "a 130-segment SAMPLES and an ACK, both delivered", s(big + ack)),
        _seq("lost_middle", "segment 50 of SAMPLES lost: counted lost, nothing wrong delivered, the ACK after it is",
             s(big[:50] + big[51:] + ack)),
        _seq("corrupted_middle", "one bit flipped in segment 60: the CRC-32 catches it (integrity)",
             s(big[:60] + [flip(big[60], 3)] + big[61:] + ack)),
        _seq("corrupted_header", "payload_len corrupted in segment 0: the message is too short (length)",
             s([flip(big[0], 3)] + big[1:] + ack)),
        _seq("duplicate_segment", "segment 20 sent twice (a CAN retransmission seen twice): out_of_order",
             s(big[:21] + [big[20]] + big[21:] + ack)),
        _seq("swapped_segments", "segments 30 and 31 swapped: the gap at 30 counts lost, 30 is then skipped",
             s(big[:30] + [big[31], big[30]] + big[32:] + ack)),
        _seq("lost_first", "segment 0 lost: the headless rest is skipped and counted once", s(big[1:] + ack)),
        _seq("lost_last_then_next", "the last segment lost; the next message's segment 0 shows it (lost), "
             "the next message is delivered", s(big[:-1] + big2)),
        _seq("lost_tail_and_head", "the tail of one message and the head of the next lost: two messages lost",
             s(big[:-1] + big2[1:] + ack)),
        _seq("estop_overtakes", "a single-frame broadcast ESTOP between two segments: delivered, SAMPLES too",
             s(big[:10] + estop + big[10:])),
        _seq("wrong_type_in_id", "every id of an ACK carries another type: integrity", s([retype(f) for f in ack])),
        _seq("truncated_last", "the last segment one byte short: length",
             s(ack[:-1] + [can.CanFrame(ack[-1].can_id, ack[-1].data[:-1])])),
        _seq("empty_frame", "a data frame with no bytes: length, and the ACK after it delivered",
             s([can.CanFrame(ack[0].can_id, b"")] + ack)),
        _seq("fd_nonzero_padding", "CAN FD padding that is not 0x00: length",
             s(fd[:-1] + [flip(fd[-1], len(fd[-1].data) - 1)])),
        _seq("fd_intact", "a CAN FD message with zero padding: delivered", s(fd)),
        _seq("timeout", "SAMPLES stalls after 5 segments for more than timeout_us: timeout; its late rest is skipped",
             s(big[:5]) + s(big[5:], t_us=10_000_000) + s(ack, t_us=20_000_000)),
        _seq("timeout_by_poll", "a message left incomplete is dropped by poll at end_us: timeout",
             s(big[:5]), end_us=1_000_000),
    ]


def main() -> None:
    """Write protocol/vectors/can.json."""
    doc = {"protocol": {"major": m.PROTOCOL_MAJOR, "minor": m.PROTOCOL_MINOR}, "valid": valid_vectors(),
           "sequences": fault_vectors()}
    OUT.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
