"""The reader's fast path (domain.recording.fast_read) gives exactly what the mcap library + protobuf give."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.writer import CompressionType

from domain.recording import fast_read, reader, schemas
from domain.recording.writer import GaitRecorder
from protocol import messages as m

FIELDS = m.SAMPLE_DTYPE.names
REAL_READ_FAST = reader._read_fast


def _write(directory: Path, blocks: list[tuple[int, int, np.ndarray]], compression: CompressionType =
           CompressionType.ZSTD, chunk_size: int = 4096) -> Path:
    rec = GaitRecorder(directory, "g0001", {"campaign_id": "t", "gait": {"gait_id": "g0001", "cycles": 1}},
                       compression=compression, chunk_size=chunk_size)
    rec.tare(m.TareResult(1.0, 2.0, 3.0, 10), 0)
    for first, t0, rows in blocks:
        rec.samples(m.Samples(first, t0, 1000, rows), t0 * 1000)
    rec.event(m.Event(1, 5, 2, 7), 5)
    rec.truth(m.SimTruth(1, 0.5, 0.1, 0.0, 2.0, 30.0, 20.0), 6)
    return rec.finish().path


def _both(path: Path, monkeypatch: pytest.MonkeyPatch) -> tuple[reader.Recording, reader.Recording, int]:
    used = []

    def spy(*args: object) -> bool:
        used.append(REAL_READ_FAST(*args))  # type: ignore[arg-type]
        return used[-1]

    with monkeypatch.context() as patch:
        patch.setattr(reader, "_read_fast", spy)
        fast = reader.read_recording(path)
        patch.setattr(reader, "_read_fast", lambda *a: False)
        slow = reader.read_recording(path)
    return fast, slow, sum(used)


def _same(a: reader.Recording, b: reader.Recording) -> None:
    assert a.index.dtype == b.index.dtype and np.array_equal(a.index, b.index)
    assert a.t_us.dtype == b.t_us.dtype and np.array_equal(a.t_us, b.t_us)
    for name in FIELDS:
        assert a.raw[name].dtype == b.raw[name].dtype and np.array_equal(a.raw[name], b.raw[name]), name
    assert np.array_equal(a.blocks, b.blocks)
    assert (a.events, a.truth, a.tare, a.message_counts) == (b.events, b.truth, b.tare, b.message_counts)


def _rows(rng: np.random.Generator, n: int, extreme: bool = False) -> np.ndarray:
    rows = np.zeros(n, m.SAMPLE_DTYPE)
    for name in FIELDS:
        info = np.iinfo(m.SAMPLE_DTYPE[name])
        rows[name] = rng.integers(info.min, info.max + 1, n) if not extreme else rng.choice(
            [info.min, info.max, 0, 1, -1 if info.min < 0 else 2, 127, 128, 16383, 16384], n)
    return rows


def test_fast_path_matches_the_library_on_edge_values(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(1)
    # first_index and t0_us 0 (omitted scalars), blocks of 1, 20 and 40 samples, values at the varint boundaries,
    # a block index out of order and a 2^40 us device time (a long varint)
    blocks = [(0, 0, _rows(rng, 20, True)), (20, 20_000, _rows(rng, 1)), (61, 61_000, _rows(rng, 40, True)),
              (21, 21_000, _rows(rng, 40)), (2**31, 2**40, _rows(rng, 20)), (2**21, 2**27, _rows(rng, 3, True)),
              (2**28 - 1, 2**21 - 1, _rows(rng, 2))]  # and 4-byte, 3-byte scalars
    fast, slow, used = _both(_write(tmp_path, blocks), monkeypatch)
    assert used == 1
    _same(fast, slow)
    assert np.all(np.diff(fast.index) >= 0) and fast.samples_lost == slow.samples_lost


def test_uncompressed_and_lz4_files_read_the_same(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(2)
    blocks = [(i * 20, i * 20_000, _rows(rng, 20)) for i in range(50)]
    for compression, fast_expected in ((CompressionType.NONE, 1), (CompressionType.LZ4, 0)):
        d = tmp_path / compression.name
        d.mkdir()
        fast, slow, used = _both(_write(d, blocks, compression), monkeypatch)
        assert used == fast_expected  # lz4: the library reads it (fast_read knows zstd and none)
        _same(fast, slow)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(sizes=st.lists(st.integers(1, 40), min_size=1, max_size=30), seed=st.integers(0, 2**16),
       chunk=st.sampled_from([512, 4096, 65536]))
def test_fast_path_matches_for_any_block_sizes(tmp_path_factory: pytest.TempPathFactory,
                                               monkeypatch: pytest.MonkeyPatch, sizes: list[int], seed: int,
                                               chunk: int) -> None:
    rng = np.random.default_rng(seed)
    blocks, first = [], int(rng.integers(0, 3))
    for n in sizes:
        blocks.append((first, first * 1000, _rows(rng, n, extreme=bool(rng.integers(0, 2)))))
        first += n + int(rng.integers(0, 2))  # some gaps
    fast, slow, used = _both(_write(tmp_path_factory.mktemp("r"), blocks, chunk_size=chunk), monkeypatch)
    assert used == 1
    _same(fast, slow)


@pytest.mark.parametrize("value", [70_000, 2**25])  # out of uint16: a 3-byte and a 4-byte varint in a packed field
def test_a_sample_value_out_of_its_type_is_read_by_the_library(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                               value: int) -> None:
    rec = GaitRecorder(tmp_path, "g0001", {"campaign_id": "t", "gait": {"gait_id": "g0001", "cycles": 1}})
    rows = _rows(np.random.default_rng(3), 20)
    fields = {n: rows[n].tolist() for n in FIELDS}
    fields["load_x"][7] = value
    rec._put("/fin/samples", schemas.SampleBlock(first_index=0, t0_us=1000, period_us=1000, count=20, **fields),
             0, 1000)
    path = rec.finish().path
    used = []
    monkeypatch.setattr(reader, "_read_fast", lambda *a: used.append(REAL_READ_FAST(*a)) or used[-1])  # type: ignore
    with pytest.raises(reader.RecordingError) as fast:
        reader.read_recording(path)
    assert used == [False]  # the fast path declined it
    monkeypatch.setattr(reader, "_read_fast", lambda *a: False)
    with pytest.raises(reader.RecordingError) as slow:
        reader.read_recording(path)
    assert str(fast.value) == str(slow.value) and "damaged recording content" in str(fast.value)


def test_split_varints_on_every_length() -> None:
    values = [0, 1, 127, 128, 2**14 - 1, 2**14, 2**21 - 1, 2**21, 2**28 - 1, 2**28, 2**35, 2**63, 2**64 - 1]
    stream = b"".join(_varint(v) for v in values)
    v = fast_read.split_varints(np.frombuffer(stream, np.uint8))
    assert [v.value(i) for i in range(len(values))] == values
    assert v.ends.tolist() == (np.cumsum([len(_varint(x)) for x in values]) - 1).tolist()
    with pytest.raises(fast_read.NoFastPath):
        fast_read.split_varints(np.frombuffer(stream + b"\x80", np.uint8))


def _varint(value: int) -> bytes:
    out = bytearray()
    while True:
        byte, value = value & 0x7F, value >> 7
        out.append(byte | (0x80 if value else 0))
        if not value:
            return bytes(out)
