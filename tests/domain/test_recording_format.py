"""Recording format 2 (issue 19): log_time on the device timeline, host time as publish_time, /fin/calibrated in
units equal to the extraction's signals; format-1 files still read."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from analysis.units import to_signals
from domain.recording import FORMAT_VERSION, calibrated
from domain.recording.reader import read_recording
from domain.recording.timeline import Timeline, at_connect
from tests.analysis.sim_campaign import run_campaign

V1 = Path(__file__).with_name("data") / "v1_gait_head.mcap"

CAMPAIGN = """\
[campaign]
id = "format-test"
material = "rigid"
fin_id = "fin-test"
operator = "ci"
device = "sim://rigid?seed=3&speed=max"

[sampling]
sample_rate_hz = 200
block_samples = 20

[tare]
samples = 100

[gait]
cycles = 4
settle_s = 0.2
rest_s = 0.3

[grid]
stroke_amplitude_deg = [30]
pitch_amplitude_deg = [20]
frequency_hz = [1.5, 2.0]
stroke_pitch_offset_deg = [0]
"""


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("format") / "c"
    return run_campaign(out, CAMPAIGN)


def _plain(path: Path) -> tuple[object, list[tuple[str, object, object]]]:
    """The summary and (topic, message record, decoded) of every message, with the plain mcap reader."""
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        rows = [(c.topic, m, d) for _, c, m, d in reader.iter_decoded_messages(log_time_order=True)]
    return summary, rows


def test_speed_max_log_time_spans_the_device_duration(campaign: Path) -> None:
    files = sorted(campaign.glob("*.mcap"))
    assert len(files) == 2
    ends = []
    for path in files:
        summary, rows = _plain(path)
        blocks = [d for topic, _, d in rows if topic == "/fin/samples"]
        first_us = blocks[0].t0_us
        last_us = max(b.t0_us + (len(b.stroke_pot) - 1) * b.period_us for b in blocks)
        period_us = blocks[-1].period_us
        log = [m.log_time for _, m, _ in rows]
        span_us = (max(log) - min(log)) / 1e3
        stats_span_us = (summary.statistics.message_end_time - summary.statistics.message_start_time) / 1e3
        assert abs(span_us - (last_us - first_us)) <= period_us, path.name
        assert stats_span_us == pytest.approx(span_us)
        assert (last_us - first_us) / 1e6 > 4 / 2.0  # the gait's cycles, not the 0.07 s of a host-time file
        # the mapping in the metadata turns a block's device time into its log time
        meta = {m.name: m.metadata for m in make_reader(open(path, "rb")).iter_metadata()}["finbench"]
        assert meta["recording_format"] == str(FORMAT_VERSION)
        tl = Timeline.from_metadata(meta)
        assert tl is not None
        for topic, m, d in rows:
            if topic == "/fin/samples":
                assert m.log_time == tl.log_time_ns(d.t0_us)
            if topic == "/fin/events":
                assert m.log_time == tl.log_time_ns(d.device_time_us)
        # publish_time is the host's clock: at speed=max the host ran far ahead of the device
        rx = [m for topic, m, _ in rows if topic == "/raw/rx"]
        host_span_us = (rx[-1].publish_time - rx[0].publish_time) / 1e3
        assert host_span_us < span_us / 2
        ends.append((min(log), max(log)))
    # one session, one timeline: the second gait starts after the first ends
    assert ends[1][0] > ends[0][1]


def test_calibrated_topic_equals_the_extraction(campaign: Path) -> None:
    path = sorted(campaign.glob("*.mcap"))[0]
    rec = read_recording(path, validate=True)
    sig = to_signals(rec)
    msgs = rec.messages["/fin/calibrated"]
    index = np.array([m.sample_index for m in msgs])
    assert len(msgs) > 50 and np.all(index % 5 == 0)  # 200 Hz sampling, 40 Hz topic: every 5th sample
    pos = np.searchsorted(rec.index, index)
    assert np.array_equal(rec.index[pos], index)
    expected = {n: getattr(sig, n) for n in ("stroke_deg", "pitch_deg", "thrust_n", "lift_n", "side_n",
                                             "stroke_current_a", "pitch_current_a", "supply_v", "power_w")}
    expected["cmd_stroke_deg"] = rec.raw["cmd_stroke"] / 100.0
    expected["cmd_pitch_deg"] = rec.raw["cmd_pitch"] / 100.0
    assert set(expected) == set(calibrated.UNITS)
    for name, values in expected.items():
        got = np.array([getattr(m, name) for m in msgs], dtype=np.float32)
        assert np.array_equal(got, values[pos].astype(np.float32)), name
    assert rec.tare is not None and abs(np.mean(expected["thrust_n"])) < 1.0  # the tare's zero, not the nominal
    assert np.array_equal([m.cycle for m in msgs], rec.raw["cycle"][pos])
    # units in the names and in the channel metadata; one message per sample at its own device time
    summary, rows = _plain(path)
    channel = next(c for c in summary.channels.values() if c.topic == "/fin/calibrated")
    assert json.loads(channel.metadata["units"]) == calibrated.UNITS
    assert channel.metadata["rate_hz"] == "40"
    assert all(name.endswith("_" + unit.lower()) for name, unit in calibrated.UNITS.items())
    tl = rec.timeline
    log = [m.log_time for topic, m, _ in rows if topic == "/fin/calibrated"]
    assert log == [tl.log_time_ns(t) for t in rec.t_us[pos]]


def test_calibrated_topic_off(tmp_path: Path) -> None:
    text = CAMPAIGN.replace("block_samples = 20", "block_samples = 20\ncalibrated_hz = 0").replace(
        "frequency_hz = [1.5, 2.0]", "frequency_hz = [2.0]")
    path = next(run_campaign(tmp_path / "c", text).glob("*.mcap"))
    rec = read_recording(path, validate=True)
    assert "/fin/calibrated" not in rec.message_counts and len(rec.index) > 0


def test_format_1_file_still_reads() -> None:
    rec = read_recording(V1, wire=True, validate=True)
    assert "recording_format" not in rec.metadata and rec.timeline is None
    assert len(rec.index) == 700 and rec.tare is not None
    sig = to_signals(rec)
    assert np.isfinite(sig.thrust_n).all()
    # format 1's wire times are its log times (the host's read time): publish_time there was device time
    with open(V1, "rb") as fh:
        rx = [m for _, c, m in make_reader(fh).iter_messages() if c.topic == "/raw/rx"]
    assert [t for t, _ in rec.wire["rx"]] == [m.log_time for m in rx]


def test_timeline_reanchors_only_when_the_device_clock_restarts() -> None:
    first = at_connect(5_000_000, 10**18)
    assert first.log_time_ns(6_000_000) == 10**18 + 10**9
    assert at_connect(9_000_000, 10**18 + 1, first, first.log_time_ns(8_000_000)) is first  # the clock ran on
    rebooted = at_connect(1_000, 10**18 + 5, first, first.log_time_ns(8_000_000))
    assert rebooted.wall_anchor_ns > first.log_time_ns(8_000_000)  # after everything recorded, no overlap
