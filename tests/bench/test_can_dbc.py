"""The DBC of the CAN mapping (issue 19): `finbench can-export --dbc` read back with cantools decodes the real frames
of a recorded CAN gait to the values the project's decoder (protocol.can reassembly + framing) gives."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cantools
import cobs.cobs as cobs
import numpy as np
from mcap.reader import make_reader

from bench.transport.can_sim import FinBus
from domain.channels import BY_FIELD
from domain.recording.can_frames import read_can_frames
from protocol import can as pcan
from protocol.framing import FrameDecoder
from protocol.messages import Samples

CAMPAIGN = """
[campaign]
material = "rigid"
fin_id = "fin-can"
operator = "pytest"
device = "{device}"
[sampling]
sample_rate_hz = 200
block_samples = 10
calibrated_hz = 0
[tare]
samples = 50
[gait]
cycles = 2
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [20]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def _finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def _messages(frames: list) -> list[tuple[list, object]]:
    """(the CAN frames, the decoded protocol message) of every device message, by the project's own decoder."""
    reassembler, decoder, pending, out = pcan.Reassembler(), FrameDecoder(), [], []
    for i, f in enumerate(frames):
        if f.direction != "rx" or not pcan.is_device_type(pcan.parse_id(f.can_id).type):
            continue
        pending.append(f)
        raw = reassembler.feed(f.can_id, f.data, i)
        if pcan.parse_id(f.can_id).last:
            if raw is not None:
                (frame,) = decoder.feed(b"\x00" + cobs.encode(raw) + b"\x00")
                out.append((pending, frame))
            pending = []
    return out


def test_the_dbc_decodes_recorded_frames_as_finbench_does(tmp_path: Path) -> None:
    with FinBus({1: ("rigid", 3)}, fd=False) as bus:
        (tmp_path / "c.toml").write_text(CAMPAIGN.format(device=bus.url(1)))
        run = _finbench("run", "c.toml", "--out", "rec", "--yes", cwd=tmp_path)
        assert run.returncode == 0, run.stderr[-2000:]
    recording = sorted((tmp_path / "rec").glob("*.mcap"))[0]
    r = _finbench("can-export", str(recording), "--dbc", "fin.dbc", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    db = cantools.database.load_file(str(tmp_path / "fin.dbc"))
    messages = _messages(read_can_frames(recording))
    kinds = {frame.name for _, frame in messages}
    assert {"SAMPLES", "STATUS", "EVENT", "ACK"} <= kinds
    checked = 0
    for segs, frame in messages:
        msg = frame.message
        for seg in segs:
            dbc_msg = db.get_message_by_frame_id(seg.can_id)
            assert dbc_msg.name.startswith(frame.name + "_Q") and dbc_msg.length == len(seg.data)
            values = db.decode_message(seg.can_id, seg.data, scaling=False, decode_choices=False)
            for name, value in values.items():
                if name == "msg_type":
                    expected = frame.type
                elif name == "seq":
                    expected = frame.seq
                elif name in ("payload_len", "crc32"):
                    continue  # framing fields: checked by the reassembly that produced `frame`
                elif isinstance(msg, Samples) and name == "count":
                    expected = len(msg.samples)
                elif isinstance(msg, Samples) and name.startswith("s") and name[1].isdigit():
                    i, field = name[1:].split("_", 1)
                    expected = msg.samples[int(i)][field]
                else:
                    expected = getattr(msg, name)
                if isinstance(expected, float):
                    assert np.float32(value) == np.float32(expected), (frame.name, name)
                else:
                    assert int(value) == int(expected), (frame.name, name, value, expected)
                checked += 1
    assert checked > 1000
    # scaled: an ADC field in its unit by the nominal scaling, as domain/channels.toml converts it
    segs, frame = next((s, f) for s, f in messages if f.name == "SAMPLES")
    scaled, name = next((v, n) for v in (db.decode_message(s.can_id, s.data) for s in segs) for n in v
                        if n.endswith("_load_x"))
    i = int(name[1:].split("_")[0])
    ch = BY_FIELD["load_x"]
    assert scaled[name] == np.float64((int(frame.message.samples[i]["load_x"]) - ch.zero_counts) * ch.per_count)
    assert db.get_message_by_name("STATUS_Q0_S0").get_signal_by_name("state").choices[2] == "RUNNING"
    # the frames sit on the recording's device timeline too (placed by their host receive time)
    with open(recording, "rb") as fh:
        rows = [(c.topic, m.log_time) for _, c, m in make_reader(fh).iter_messages()]
    samples = [t for topic, t in rows if topic == "/fin/samples"]
    frames = [t for topic, t in rows if topic == "/can/frames"]
    period_ns = 1e9 / 200
    assert frames and min(samples) - 1e9 <= min(frames) and max(frames) <= max(samples) + 20 * period_ns
    assert max(frames) - min(frames) > 0.5 * (max(samples) - min(samples))  # spread over the gait, not bunched
    # BLF export: each frame at its MCAP log time (the device timeline), not the host's receive time
    r = _finbench("can-export", str(recording), "-o", "gait.blf", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    import can

    with can.BLFReader(str(tmp_path / "gait.blf")) as reader:
        stamps = [f.timestamp for f in reader]
    assert len(stamps) == len(frames)
    assert np.allclose(sorted(stamps), sorted(t / 1e9 for t in frames), atol=2e-6)  # BLF keeps 10 us steps


def test_bad_recordings_and_outputs_are_one_line_with_nothing_written(tmp_path: Path) -> None:
    gait = sorted((Path(__file__).resolve().parents[2] / "recordings" / "rigid" / "backward").glob("*.mcap"))[0]
    data = gait.read_bytes()
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0x40
    for name, content in (("empty.mcap", b""), ("truncated.mcap", data[: len(data) // 2]),
                          ("magic.mcap", b"XXXXXXXX" + data[8:]), ("text.mcap", b"hello, not a recording\n" * 9),
                          ("canflip.mcap", bytes(flipped))):
        (tmp_path / name).write_bytes(content)
        r = _finbench("can-export", name, "-o", "c.blf", cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and name in lines[0], (name, r.stderr)
        assert "--recover" not in lines[0] or "finbench extract --recover" in lines[0]
        assert not (tmp_path / "c.blf").exists(), name
    (tmp_path / "ok.mcap").write_bytes(data)
    for args in (("ok.mcap", "-o", "nodir/x.blf"), ("--dbc", "nodir/x.dbc"), ("ok.mcap", "-o", "ok.mcap")):
        r = _finbench("can-export", *args, cwd=tmp_path)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and args[-1] in lines[0], (args, r.stderr)
    assert not (tmp_path / "nodir").exists() and (tmp_path / "ok.mcap").read_bytes() == data
