"""The CAN mapping in Python against the shared vectors, plus property tests: round trips, loss never misdelivers."""

from __future__ import annotations

import json
import random

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import can, can_defs
from protocol import messages as m
from tests.conftest import VECTORS

DOC = json.loads((VECTORS / "can.json").read_text())


def test_vectors_match_this_protocol_version() -> None:
    assert (DOC["protocol"]["major"], DOC["protocol"]["minor"]) == (m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR)


def test_segmentation_vectors() -> None:
    for v in DOC["valid"]:
        raw = bytes.fromhex(v["frame_hex"])
        got = [{"id": f.can_id, "data_hex": f.data.hex()} for f in can.segment(raw, v["node"], v["fd"])]
        assert got == v["frames"], v["name"]
        r = can.Reassembler()
        out = [r.feed(f["id"], bytes.fromhex(f["data_hex"]), 0) for f in v["frames"]]
        assert out[-1] == raw and all(o is None for o in out[:-1]), v["name"]
        assert all(can.parse_id(f["id"]).node == v["node"] for f in v["frames"])


def test_fault_sequence_vectors() -> None:
    for v in DOC["sequences"]:
        r = can.Reassembler(timeout_us=v["timeout_us"])
        delivered = []
        for f in v["frames"]:
            raw = r.feed(f["id"], bytes.fromhex(f["data_hex"]), f["t_us"])
            if raw is not None:
                delivered.append(raw.hex())
        if v["end_us"] is not None:
            r.poll(v["end_us"])
        assert delivered == v["delivered"], v["name"]
        assert r.errors == v["errors"], v["name"]
        assert r.messages == v["messages"], v["name"]


def test_estop_wins_arbitration_over_everything() -> None:
    estop = can.segment_message(m.Estop(), 0, can_defs.MAX_NODE)[0].can_id
    others = [can.make_id(cls.TYPE, 1, False, 0, 0) for cls in m.MESSAGE_CLASSES if cls is not m.Estop]
    assert all(estop < other for other in others)
    event = can.make_id(m.Event.TYPE, 63, True, 7, 255)
    assert event < can.make_id(m.Samples.TYPE, 1, False, 0, 0) and event < can.make_id(m.Ack.TYPE, 1, False, 0, 0)


def test_id_fields_round_trip() -> None:
    cid = can.make_id(0x85, 17, True, 5, 113)
    f = can.parse_id(cid)
    assert (f.type, f.node, f.last, f.msg_seq, f.index, f.priority) == (0x85, 17, True, 5, 113, 6)
    assert cid < 1 << 29


payloads = st.binary(min_size=0, max_size=m.MAX_PAYLOAD)


@settings(max_examples=150, deadline=None)
@given(payloads, st.integers(0, 255), st.integers(0, 255), st.integers(1, can_defs.MAX_NODE), st.booleans())
def test_round_trip(payload: bytes, msg_type: int, seq: int, node: int, fd: bool) -> None:
    raw = can.frame_bytes(msg_type, seq, payload)
    frames = can.segment(raw, node, fd)
    size = can_defs.FD_SEGMENT if fd else can_defs.CLASSIC_SEGMENT
    assert all(len(f.data) <= size for f in frames)
    r = can.Reassembler()
    out = [r.feed(f.can_id, f.data, i) for i, f in enumerate(frames)]
    assert out[-1] == raw and r.messages == 1 and not any(r.errors.values())


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=9, max_size=600), st.booleans(), st.integers(0, 10**6), st.sampled_from(["drop", "flip"]))
def test_lost_or_corrupted_segment_is_counted_never_delivered_wrong(payload: bytes, fd: bool, pick: int,
                                                                     fault: str) -> None:
    raw = can.frame_bytes(m.Samples.TYPE, 3, payload)
    frames = can.segment(raw, 2, fd)
    i = pick % len(frames)
    if fault == "drop":
        if len(frames) == 1:
            return
        bad = frames[:i] + frames[i + 1:]
    else:
        data = bytearray(frames[i].data)
        data[pick % len(data)] ^= 1 << (pick % 8)
        bad = frames[:i] + [can.CanFrame(frames[i].can_id, bytes(data), fd)] + frames[i + 1:]
    follow = can.segment_message(m.Ack(1, 2), 4, 2, fd)
    r = can.Reassembler()
    out = [r.feed(f.can_id, f.data, 0) for f in bad + follow]
    delivered = [o for o in out if o is not None]
    assert delivered == [can.frame_bytes(m.Ack.TYPE, 4, m.Ack(1, 2).encode())]
    # a lost last segment followed only by single-frame messages (which never disturb a reassembly) is counted
    # when the reassembly times out
    r.poll(r.timeout_us)
    assert sum(r.errors.values()) >= 1


def test_interleaved_noise_never_delivers_a_wrong_message() -> None:
    rng = random.Random(4)
    raws = [can.frame_bytes(m.Samples.TYPE, s, rng.randbytes(rng.randrange(0, 300))) for s in range(40)]
    frames = [f for s, raw in enumerate(raws) for f in can.segment(raw, 1)]
    kept = [f for f in frames if rng.random() > 0.03]
    r = can.Reassembler()
    out = {o for o in (r.feed(f.can_id, f.data, 0) for f in kept) if o is not None}
    assert out <= set(raws) and r.messages == len(out) and sum(r.errors.values()) >= 1


def test_can_section_loads_strictly() -> None:
    from protocol.codegen_can import load_can
    from protocol.spec import load

    c = load_can(load())
    assert c.priorities[m.Estop.TYPE] == 0 and min(c.priorities.values()) == 0
    assert c.max_node == can_defs.MAX_NODE
