"""Recorder: real MCAP files written, read back end to end through the summary, decoded with their own schemas."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from bench.campaign import Gait, GaitStep
from domain.recording import writer as rc
from domain.recording.reader import RecordingError, read_recording
from protocol.framing import FrameDecoder, FrameEncoder
from protocol.messages import SAMPLE_DTYPE, Event, EventKind, Samples, SimTruth, State, Status, TareResult

STEP = GaitStep(3, Gait(1.5, 32.5, 25.0, -22.5), Gait(1.5, 32.5, 25.0, -22.5), True, "run", "run")
META = {"campaign_id": "c1", "material": "rigid", "gait": STEP.gait.to_dict(), "gait_id": STEP.gait_id}


def _blocks(n_blocks: int, per_block: int = 20, seed: int = 0) -> list[Samples]:
    rng = np.random.default_rng(seed)
    out = []
    for b in range(n_blocks):
        rows = np.zeros(per_block, SAMPLE_DTYPE)
        for name in SAMPLE_DTYPE.names:
            info = np.iinfo(SAMPLE_DTYPE[name])
            rows[name] = rng.integers(info.min, info.max, per_block, endpoint=True)
        out.append(Samples(first_index=b * per_block, t0_us=b * per_block * 1000, period_us=1000, samples=rows))
    return out


def _record(directory: Path, blocks: list[Samples]) -> tuple[rc.Finished, bytes]:
    enc = FrameEncoder()
    rec = rc.GaitRecorder(directory, STEP.gait_id, META, {"campaign.toml": ("application/toml", b"[campaign]\n")})
    rec.gait(STEP.to_dict(), 10, 1)
    rec.raw("tx", b"\x00hello\x00", 2)
    rx = bytearray()
    msgs = [Status(state=State.RUNNING, fault_flags=0, device_time_us=5, samples_dropped=0),
            Event(kind=EventKind.GAIT_STARTED, device_time_us=6, cycle=0, sample_index=0),
            TareResult(offset_x=32768.5, offset_y=32700.0, offset_z=32800.0, samples=500), *blocks,
            SimTruth(cycle=1, thrust_n=0.5, lift_n=0.1, side_n=0.0, power_w=3.0, stroke_amplitude_deg=30.0,
                     pitch_amplitude_deg=20.0)]
    for t, msg in enumerate(msgs, 10):
        wire = enc.encode(msg)
        rx += wire
        rec.raw("rx", wire, t)
        rec.frame(msg, t)
    rec.link_stats({"crc": 2, "sequence_gap": 1, "samples_lost": 0}, 99)
    return rec.finish(), bytes(rx)


def test_round_trip_end_to_end(tmp_path: Path) -> None:
    blocks = _blocks(50)
    done, rx = _record(tmp_path, blocks)
    assert done.path == tmp_path / f"{STEP.gait_id}.mcap" and done.path.exists()
    assert not (tmp_path / rc.partial_name(STEP.gait_id)).exists()
    assert done.sha256 == rc.sha256_of(done.path)
    rec = read_recording(done.path, wire=True, validate=True)
    expected = np.concatenate([b.samples for b in blocks])
    assert np.array_equal(rec.sample_rows(), expected)
    assert np.array_equal(rec.index, np.arange(1000))
    assert rec.message_counts["/fin/samples"] == 50
    assert rec.metadata["material"] == "rigid" and json.loads(rec.metadata["gait"])["frequency_hz"] == 1.5
    assert rec.attachments["campaign.toml"] == b"[campaign]\n"
    assert rec.messages["/fin/status"][0].state == "RUNNING"
    assert rec.messages["/fin/events"][0].kind == "GAIT_STARTED"
    assert rec.messages["/fin/tare"][0].offset_x == pytest.approx(32768.5)
    assert rec.messages["/fin/truth"][0].thrust_n == pytest.approx(0.5)
    assert rec.messages["/fin/gait"][0].gait_id == STEP.gait_id
    assert rec.messages["/fin/link"][0].crc == 2
    assert rec.wire_bytes("rx") == rx and rec.wire_bytes("tx") == b"\x00hello\x00"
    # the raw stream alone reproduces every frame (exact replay)
    frames = FrameDecoder().feed(rec.wire_bytes("rx"))
    assert [f.name for f in frames].count("SAMPLES") == 50


def test_summary_and_schemas_are_registered(tmp_path: Path) -> None:
    done, _ = _record(tmp_path, _blocks(5))
    with open(done.path, "rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None and summary.statistics is not None
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics["/fin/samples"] == "finbench.SampleBlock"
    assert set(topics) == set(rc.schemas.TOPICS)
    assert all(s.encoding == "protobuf" for s in summary.schemas.values())
    assert all(c.message_encoding == "protobuf" for c in summary.channels.values())


def test_abort_leaves_nothing(tmp_path: Path) -> None:
    rec = rc.GaitRecorder(tmp_path, "g0000_x", META)
    for b in _blocks(3):
        rec.samples(b, 1)
    rec.abort()
    assert list(tmp_path.iterdir()) == []


def test_writer_killed_before_finish_leaves_no_final_file(tmp_path: Path) -> None:
    code = (
        "import os, signal, sys\n"
        "sys.path.insert(0, sys.argv[2])\n"
        "from tests.domain.test_recording import _blocks, META\n"
        "from domain.recording.writer import GaitRecorder\n"
        "rec = GaitRecorder(sys.argv[1], 'g0001_killed', META)\n"
        "for b in _blocks(3000):\n"
        "    rec.samples(b, 1)\n"
        "rec._fh.flush()\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path), str(root)], timeout=120)
    assert r.returncode == -9
    assert not (tmp_path / "g0001_killed.mcap").exists()
    partial = tmp_path / rc.partial_name("g0001_killed")
    assert partial.exists() and partial.stat().st_size > 0
    with pytest.raises(RecordingError, match="(did not finish|incomplete or damaged).*re-run this gait"):
        read_recording(partial, wire=True, validate=True)


def test_truncated_file_is_a_clear_error(tmp_path: Path) -> None:
    done, _ = _record(tmp_path, _blocks(20))
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(done.path.read_bytes()[: done.size // 2])
    with pytest.raises(RecordingError, match="bad.mcap"):
        read_recording(bad, wire=True, validate=True)
