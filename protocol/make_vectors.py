"""Writes the shared test vectors protocol/vectors/{valid,malformed}.json (run by hand when the protocol changes).

The committed JSON files are the contract: the C and Python test suites both read them, so a codec change that
alters any byte fails both suites until the vectors are deliberately regenerated and reviewed.
"""

from __future__ import annotations

import json
import struct
import zlib
from pathlib import Path
from typing import Any

import numpy as np
from cobs import cobs

from protocol import messages as m
from protocol.framing import encode_frame, encode_message

VECTOR_DIR = Path(__file__).with_name("vectors")


def _samples(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = np.zeros(n, m.SAMPLE_DTYPE)
    for name in m.SAMPLE_DTYPE.names:
        info = np.iinfo(m.SAMPLE_DTYPE[name])
        out[name] = rng.integers(info.min, info.max, n, endpoint=True)
    return out


def valid_messages() -> list[tuple[str, Any]]:
    """One or more instances of every message type, covering edge values."""
    return [
        ("hello", m.Hello(m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR)),
        ("hello_future_major", m.Hello(2, 7)),
        ("set_gait_forward", m.SetGait(1.5, 32.5, 25.0, -22.5, 10, m.Direction.FORWARD)),
        ("set_gait_backward", m.SetGait(0.75, 55.0, 38.0, 45.0, 10, m.Direction.BACKWARD)),
        ("start", m.Start()),
        ("stop", m.Stop()),
        ("estop", m.Estop()),
        ("tare", m.Tare(500)),
        ("heartbeat", m.Heartbeat(0xFFFFFFFF)),
        ("configure", m.Configure(1000, 0xFF, 25, 250)),
        ("get_status", m.GetStatus()),
        ("clear_fault", m.ClearFault()),
        ("sim_fixture_pose", m.SimFixture(m.FixtureKind.POSE, 30.0, -15.0, 0.0, 0.0, 0.0, 1)),
        ("sim_fixture_mass", m.SimFixture(m.FixtureKind.MASS, 0.0, 0.0, 0.981, 0.0, -0.4905, 0)),
        ("info", m.Info(m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR, "fin-sim 0.1.0+abcdef", "sim-pdms-1-10",
                        1000, 1000, 25, 250)),
        ("ack", m.Ack(m.SetGait.TYPE, 3)),
        ("nack_out_of_range", m.Nack(m.SetGait.TYPE, 4, m.NackReason.OUT_OF_RANGE, m.State.IDLE)),
        ("status_fault", m.Status(m.State.FAULT, m.FaultFlag.WATCHDOG | m.FaultFlag.LIMIT, 2**40 + 7, 12)),
        ("samples_one", m.Samples(0, 0, 1000, _samples(1, 1))),
        ("samples_block", m.Samples(123456, 5_000_000, 1000, _samples(25, 2))),
        ("samples_max", m.Samples(0xFFFFFFF0, 2**63, 500, _samples(m.Samples.MAX_COUNT, 3))),
        ("samples_empty", m.Samples(7, 7000, 1000, _samples(0, 4))),
        ("event_cycle", m.Event(m.EventKind.CYCLE_BOUNDARY, 1_234_567, 3, 1234)),
        ("tare_result", m.TareResult(32768.25, 32767.5, 32770.0, 500)),
        ("sim_truth", m.SimTruth(5, 1.25, -0.125, 0.0625, 6.5, 31.5, 24.75)),
    ]


def _raw_frame(msg_type: int, seq: int, payload: bytes, length: int | None = None, crc_xor: int = 0) -> bytes:
    body = struct.pack("<BBH", msg_type, seq, len(payload) if length is None else length) + payload
    crc = zlib.crc32(body) ^ crc_xor
    return b"\x00" + cobs.encode(body + struct.pack("<I", crc)) + b"\x00"


def malformed_vectors() -> list[dict[str, Any]]:
    """Byte streams with the errors and surviving frames each must produce."""
    hello = m.Hello(1, 0)
    good = encode_message(hello, 0)
    flipped = bytearray(encode_message(m.Tare(500), 1))
    flipped[3] ^= 0x01 if flipped[3] != 0x01 else 0x02  # keep it nonzero so the frame stays one chunk
    cases: list[tuple[str, bytes, dict[str, int], list[str], str]] = [
        ("bad_crc", _raw_frame(m.Tare.TYPE, 0, m.Tare(500).encode(), crc_xor=0x1), {"crc": 1}, [],
         "CRC of the frame does not match"),
        ("bit_flip", bytes(flipped), {"crc": 1}, [], "one bit flipped in transit"),
        ("length_field_mismatch", _raw_frame(m.Tare.TYPE, 0, m.Tare(500).encode(), length=3), {"length": 1}, [],
         "payload_len says 3, payload is 2 bytes (CRC valid)"),
        ("too_short", b"\x00" + cobs.encode(b"\x01\x02\x03") + b"\x00", {"length": 1}, [],
         "fewer bytes than header + CRC"),
        ("payload_wrong_size", _raw_frame(m.SetGait.TYPE, 0, b"\x01\x02\x03"), {"length": 1}, [],
         "valid frame, but SET_GAIT needs 19 payload bytes"),
        ("samples_count_too_big", _raw_frame(m.Samples.TYPE, 0, struct.pack("<IQIB", 0, 0, 1000, 41)),
         {"length": 1}, [], "SAMPLES claims 41 items (max 40) with no item bytes"),
        ("unknown_type", _raw_frame(0x7F, 0, b"abc"), {"unknown_type": 1}, [], "type 0x7F is not defined"),
        ("cobs_broken", b"\x00\x05\x01\x02\x00", {"framing": 1}, [], "COBS code byte points past the chunk end"),
        ("oversize", b"\x00" + b"\x01" * (m.MAX_ENCODED + 10) + b"\x00", {"length": 1}, [],
         "more bytes than the largest frame before a delimiter"),
        ("sequence_gap", encode_message(hello, 0) + encode_message(hello, 5), {"sequence_gap": 1},
         ["HELLO", "HELLO"], "seq 0 then 5: a gap of 4 frames, both frames delivered"),
        ("sequence_wrap", encode_message(hello, 255) + encode_message(hello, 0), {}, ["HELLO", "HELLO"],
         "seq 255 then 0 is not a gap"),
        ("garbage_then_frame", b"\x13\x37\xff\xfe" + good, {"framing": 1}, ["HELLO"],
         "line noise before a frame is cut off by the frame's leading delimiter"),
        ("empty_chunks", b"\x00\x00\x00" + good + b"\x00\x00", {}, ["HELLO"], "repeated delimiters are ignored"),
        ("truncated_frame", good[:-3] + good, {"framing": 1}, ["HELLO"],
         "a frame cut short (its end lost) breaks COBS; the next frame survives"),
    ]
    out = [{"name": n, "hex": b.hex(), "errors": e, "frames": f, "note": note} for n, b, e, f, note in cases]
    return out + edge_payload_vectors()


def _info_with_device_id(raw: bytes) -> bytes:
    """An INFO payload whose device_id field (str16) holds exactly `raw` (NUL-padded)."""
    payload = bytearray(m.Info(m.PROTOCOL_MAJOR, m.PROTOCOL_MINOR, "fin-sim", "x", 1000, 1000, 25, 250).encode())
    start = 2 + 24  # protocol_major, protocol_minor, firmware_build_id str24
    payload[start:start + 16] = raw.ljust(16, b"\0")
    return bytes(payload)


def _tare_with_bits(bits: int) -> bytes:
    """A TARE_RESULT payload whose first f32 (offset_x) has these binary32 bits."""
    payload = bytearray(m.TareResult(1.0, 2.0, 3.0, 500).encode())
    payload[0:4] = struct.pack("<I", bits)
    return bytes(payload)


def edge_payload_vectors() -> list[dict[str, Any]]:
    """The one rule for strings and NaN (definition.toml), checked by both codecs: a string is the bytes before its
    first NUL and must be UTF-8 (else the payload is malformed: a length error); an f32 NaN of any payload decodes as
    NaN and re-encodes as 0x7FC00000. `reencoded_payload_hex`: the last frame's message, decoded then encoded."""
    info, tare = m.Info.TYPE, m.TareResult.TYPE
    canonical = _tare_with_bits(0x7FC00000)
    cases = [
        ("string_bytes_after_nul", _raw_frame(info, 0, _info_with_device_id(b"sim\0junk\xff")), {}, ["INFO"],
         _info_with_device_id(b"sim"), "the text ends at the first NUL: both decoders give 'sim'"),
        ("string_invalid_utf8", _raw_frame(info, 0, _info_with_device_id(b"sim\xff")), {"length": 1}, [], None,
         "a string that is not UTF-8 makes the payload malformed"),
        ("string_cut_utf8", _raw_frame(info, 0, _info_with_device_id(b"abcdefghijklmno\xc3")), {"length": 1}, [],
         None, "a two-byte UTF-8 sequence cut by the field's end"),
        ("string_overlong_utf8", _raw_frame(info, 0, _info_with_device_id(b"a\xc0\xafb")), {"length": 1}, [], None,
         "an overlong encoding of '/' is not UTF-8"),
        ("string_utf8_ok", _raw_frame(info, 0, _info_with_device_id("flosse-ü-€".encode())), {}, ["INFO"],
         _info_with_device_id("flosse-ü-€".encode()), "multi-byte UTF-8 is kept byte for byte"),
        ("f32_signalling_nan", _raw_frame(tare, 0, _tare_with_bits(0x7F800001)), {}, ["TARE_RESULT"], canonical,
         "a signalling NaN decodes as NaN and re-encodes as the quiet NaN 0x7FC00000"),
        ("f32_nan_payload", _raw_frame(tare, 0, _tare_with_bits(0xFFC12345)), {}, ["TARE_RESULT"], canonical,
         "a negative NaN with a payload re-encodes as 0x7FC00000 too"),
    ]
    return [{"name": n, "hex": b.hex(), "errors": e, "frames": f, "note": note,
             **({"reencoded_payload_hex": r.hex()} if r is not None else {})} for n, b, e, f, r, note in cases]


def main() -> None:
    """Write both vector files."""
    VECTOR_DIR.mkdir(exist_ok=True)
    valid = []
    for i, (name, msg) in enumerate(valid_messages()):  # fields as decoded: floats exactly as binary32
        seq = (i * 37) & 0xFF
        valid.append({
            "name": name, "type": msg.NAME, "type_id": msg.TYPE, "seq": seq,
            "fields": type(msg).decode(msg.encode()).to_dict(), "payload_hex": msg.encode().hex(),
            "hex": encode_frame(msg.TYPE, seq, msg.encode()).hex(),
        })
    doc = {"protocol": {"major": m.PROTOCOL_MAJOR, "minor": m.PROTOCOL_MINOR}, "vectors": valid}
    (VECTOR_DIR / "valid.json").write_text(json.dumps(doc, indent=1) + "\n")
    bad = {"protocol": doc["protocol"], "vectors": malformed_vectors()}
    (VECTOR_DIR / "malformed.json").write_text(json.dumps(bad, indent=1) + "\n")
    print(f"wrote {len(valid)} valid and {len(bad['vectors'])} malformed vectors to {VECTOR_DIR}")


if __name__ == "__main__":
    main()
