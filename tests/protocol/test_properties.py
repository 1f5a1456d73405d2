"""Hypothesis properties: every message round-trips; arbitrary and mutated byte streams never raise."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import messages as m
from protocol.framing import ERROR_KINDS, FrameDecoder, FrameEncoder, encode_frame
from protocol.spec import load

DEFN = load()
_INT_RANGES = {
    "u8": (0, 2**8 - 1), "u16": (0, 2**16 - 1), "u32": (0, 2**32 - 1), "u64": (0, 2**64 - 1),
    "i8": (-(2**7), 2**7 - 1), "i16": (-(2**15), 2**15 - 1), "i32": (-(2**31), 2**31 - 1),
}


def _field_strategy(f):
    if f.is_string:
        return st.text(st.characters(min_codepoint=1, max_codepoint=0x7F), max_size=f.size)
    if f.type == "f32":
        return st.floats(width=32, allow_nan=False)
    lo, hi = _INT_RANGES[f.type]
    return st.integers(lo, hi)


def _items_strategy(struct, max_count):
    def build(rows):
        arr = np.zeros(len(rows), m.SAMPLE_DTYPE)
        for i, row in enumerate(rows):
            arr[i] = tuple(row)
        return arr

    row = st.tuples(*[_field_strategy(f) for f in struct.fields])
    return st.lists(row, max_size=max_count).map(build)


def _message_strategy(spec_msg):
    cls = m.BY_NAME[spec_msg.name]
    kwargs = {f.name: _field_strategy(f) for f in spec_msg.fields if f.name != spec_msg.count_field}
    if spec_msg.repeated:
        kwargs[f"{spec_msg.repeated.name}s"] = _items_strategy(spec_msg.repeated, spec_msg.max_count)
    return st.builds(cls, **kwargs)


any_message = st.one_of([_message_strategy(msg) for msg in DEFN.messages.values()])


@settings(max_examples=400, deadline=None)
@given(msgs=st.lists(any_message, min_size=1, max_size=8), first_seq=st.integers(0, 255))
def test_round_trip_every_message_type(msgs, first_seq):
    enc = FrameEncoder(first_seq)
    stream = b"".join(enc.encode(x) for x in msgs)
    dec = FrameDecoder()
    frames = dec.feed(stream)
    assert [f.message for f in frames] == msgs
    assert sum(dec.errors.values()) == 0


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=4000), chunk=st.integers(1, 600))
def test_random_bytes_never_raise(data, chunk):
    dec = FrameDecoder()
    for i in range(0, len(data), chunk):
        for f in dec.feed(data[i : i + chunk]):
            assert f.type in m.BY_TYPE
    assert set(dec.errors) == set(ERROR_KINDS)


@settings(max_examples=300, deadline=None)
@given(msgs=st.lists(any_message, min_size=1, max_size=5), data=st.data())
def test_mutated_streams_never_raise_and_keep_untouched_frames(msgs, data):
    frames = [encode_frame(x.TYPE, i, x.encode()) for i, x in enumerate(msgs)]
    victim = data.draw(st.integers(0, len(frames) - 1))
    raw = bytearray(frames[victim])
    for _ in range(data.draw(st.integers(1, 4))):
        pos = data.draw(st.integers(0, len(raw) - 1))
        op = data.draw(st.sampled_from(["flip", "drop", "dup", "insert"]))
        if op == "flip":
            raw[pos] ^= 1 << data.draw(st.integers(0, 7))
        elif op == "drop" and len(raw) > 1:
            del raw[pos]
        elif op == "dup":
            raw.insert(pos, raw[pos])
        else:
            raw.insert(pos, data.draw(st.integers(0, 255)))
    frames[victim] = bytes(raw)
    dec = FrameDecoder()
    got = dec.feed(b"".join(frames) + b"\x00")  # a final delimiter flushes a frame whose end was dropped
    delivered = [f.message for f in got]
    # never a wrong message: CRC-32 catches these few mutations
    assert all(d in msgs for d in delivered)
    # every untouched frame survives, in order
    it = iter(delivered)
    assert all(any(d == want for d in it) for i, want in enumerate(msgs) if i != victim)
    # a mutated frame that did not survive was counted as an error
    if len(delivered) < len(msgs):
        assert sum(dec.errors.values()) >= 1
