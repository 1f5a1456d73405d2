"""The Python codec against the shared vectors: exact bytes for valid messages, exact error counts for bad ones."""

from __future__ import annotations

import random

from protocol import messages as m
from protocol.framing import ERROR_KINDS, FrameDecoder, encode_frame
from tests.conftest import load_vectors


def test_every_message_type_has_a_vector(valid_vectors):
    assert {v["type"] for v in valid_vectors} == set(m.BY_NAME)


def test_vector_protocol_version_matches_codec():
    import json

    from tests.conftest import VECTORS

    doc = json.loads((VECTORS / "valid.json").read_text())
    assert (doc["protocol"]["major"], doc["protocol"]["minor"]) == (m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR)


def test_encode_matches_vector_bytes(valid_vectors):
    for v in valid_vectors:
        msg = m.BY_NAME[v["type"]].from_dict(v["fields"])
        assert msg.encode().hex() == v["payload_hex"], v["name"]
        assert encode_frame(msg.TYPE, v["seq"], msg.encode()).hex() == v["hex"], v["name"]


def test_decode_matches_vector_fields(valid_vectors):
    for v in valid_vectors:
        dec = FrameDecoder()
        frames = dec.feed(bytes.fromhex(v["hex"]))
        assert len(frames) == 1, v["name"]
        assert frames[0].seq == v["seq"] and frames[0].name == v["type"]
        assert frames[0].message.to_dict() == v["fields"], v["name"]
        assert sum(dec.errors.values()) == 0


def test_malformed_vectors_give_their_errors(malformed_vectors):
    for v in malformed_vectors:
        for step in (None, 1, 7):  # all at once, byte by byte, odd chunks
            dec = FrameDecoder()
            data = bytes.fromhex(v["hex"])
            chunks = [data] if step is None else [data[i : i + step] for i in range(0, len(data), step)]
            frames = [f for c in chunks for f in dec.feed(c)]
            expected = {k: v["errors"].get(k, 0) for k in ERROR_KINDS}
            assert dict(dec.errors) == expected, (v["name"], step)
            assert [f.name for f in frames] == v["frames"], (v["name"], step)
            if "reencoded_payload_hex" in v:  # the string/NaN rule (definition.toml): decode, then encode
                assert frames[-1].message.encode().hex() == v["reencoded_payload_hex"], v["name"]


def test_concatenated_vectors_with_garbage_all_decode_in_order(valid_vectors):
    rng = random.Random(7)
    stream = bytearray()
    for v in valid_vectors:
        stream += rng.randbytes(rng.randint(0, 40))
        stream += bytes.fromhex(v["hex"])
    stream += rng.randbytes(17)
    dec = FrameDecoder()
    frames = []
    pos = 0
    while pos < len(stream):
        n = rng.randint(1, 300)
        frames += dec.feed(bytes(stream[pos : pos + n]))
        pos += n
    assert [(f.name, f.seq) for f in frames] == [(v["type"], v["seq"]) for v in valid_vectors]


def test_malformed_file_loads():
    assert len(load_vectors("malformed")) >= 10
