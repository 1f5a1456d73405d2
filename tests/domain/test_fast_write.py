"""The recorder's FastWriter writes byte-for-byte the file mcap's own Writer writes."""

from __future__ import annotations

import io

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from domain.recording.fast_write import FastWriter


def _file(cls: type, messages: list[tuple[int, int, bytes, int, int]], chunk_size: int,
          compression: CompressionType) -> bytes:
    out = io.BytesIO()
    w = cls(out, chunk_size=chunk_size, compression=compression)
    w.start(profile="", library="t")
    schema = w.register_schema("s", "protobuf", b"x")
    channels = [w.register_channel(f"/c{i}", "protobuf", schema) for i in range(3)]
    w.add_metadata("m", {"k": "v"})
    for n, (ch, log_time, data, publish_time, seq) in enumerate(messages):
        w.add_message(channels[ch], log_time, data, publish_time, seq)
        if n == len(messages) // 2:
            w.add_attachment(log_time, log_time, "a.txt", "text/plain", b"hello")
    w.finish()
    return out.getvalue()


@settings(max_examples=40, deadline=None)
@given(msgs=st.lists(st.tuples(st.integers(0, 2), st.integers(0, 2**63 - 1), st.binary(max_size=300),
                               st.integers(0, 2**63 - 1), st.integers(0, 2**32 - 1)), max_size=200),
       chunk=st.sampled_from([0, 64, 1024, 65536]),
       compression=st.sampled_from([CompressionType.ZSTD, CompressionType.NONE]))
def test_same_bytes_as_mcap(msgs: list[tuple[int, int, bytes, int, int]], chunk: int,
                            compression: CompressionType) -> None:
    ours = _file(FastWriter, msgs, chunk, compression)
    assert ours == _file(Writer, msgs, chunk, compression)
    got = [(m.log_time, m.data) for _, _, m in make_reader(io.BytesIO(ours)).iter_messages(log_time_order=False)]
    assert got == [(t, d) for _, t, d, _, _ in msgs]


def test_unchunked_writer_falls_back() -> None:
    rng = np.random.default_rng(0)
    msgs = [(int(rng.integers(0, 3)), i, rng.bytes(20), i, i) for i in range(50)]
    out = io.BytesIO()
    w = FastWriter(out, use_chunking=False)
    w.start()
    sid = w.register_schema("s", "protobuf", b"x")
    chans = [w.register_channel(f"/c{i}", "protobuf", sid) for i in range(3)]
    for ch, t, d, p, s in msgs:
        w.add_message(chans[ch], t, d, p, s)
    w.finish()
    assert len(list(make_reader(io.BytesIO(out.getvalue())).iter_messages())) == 50
