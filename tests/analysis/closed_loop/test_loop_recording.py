"""A closed loop on sim:// is recorded into one MCAP; replayed through the mock device it flies the same run."""

from __future__ import annotations

import csv
import json

import pytest
from click.testing import CliRunner

from bench.cli import main
from bench.transport import fin_sim_path
from domain.recording.reader import read_recording

pytestmark = pytest.mark.skipif(not fin_sim_path().exists(), reason="fin-sim not built (make -C firmware host)")

CYCLES = 12


def _fly(device: str, out, *extra: str, mission: str = "speed:0.2"):
    return CliRunner().invoke(main, ["closed-loop", "--device", device, "--mission", mission, "--cycles",
                                     str(CYCLES), "--out", str(out), *extra])


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    out = tmp_path_factory.mktemp("loop") / "sim"
    res = _fly("sim://pdms-1-10?seed=3", out)
    assert res.exit_code == 0, res.output
    return out


def test_the_recording_holds_the_link_every_frame_and_every_cycle_gait(flown):
    rec = read_recording(flown / "device.mcap", wire=True, validate=True)
    assert rec.metadata["kind"] == "closed-loop"
    spec = json.loads(rec.metadata["closed_loop"])
    assert spec["mission"] == "speed:0.2" and spec["cycles"] == CYCLES
    assert json.loads(rec.metadata["device_info"])["sample_rate_hz"] == 1000
    assert rec.message_counts["/fin/gait"] == CYCLES
    assert rec.wire["tx"] and rec.wire["rx"]
    device_cycles = _rows(flown / "device_cycles.csv")
    measured = [int(r["device_cycle"]) for r in device_cycles]
    assert set(measured) <= set(rec.raw["cycle"].tolist())  # the samples of every measured cycle are in it
    assert {t["cycle"] for t in rec.truth} >= set(measured)  # and their SIM_TRUTH
    assert not list(flown.glob(".*.partial"))


def test_each_cycles_predicted_interval_stands_beside_its_measured_means(flown):
    """/loop/cycle, read with the plain mcap reader and the schema stored in the file."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    with open(flown / "device.mcap", "rb") as fh:
        msgs = [m for _, _, _, m in make_reader(fh, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages(topics=["/loop/cycle"])]
    rows = _rows(flown / "cycles.csv")
    assert len(msgs) == len(rows) == CYCLES
    for m, r in zip(msgs, rows, strict=True):
        assert m.cycle == int(r["cycle"])
        assert m.measured_thrust_n == float(r["measured_thrust_n"])
        assert m.predicted_thrust_lo_n <= m.predicted_thrust_n <= m.predicted_thrust_hi_n
        assert m.inside_domain


def test_the_replayed_loop_measures_exactly_what_the_device_measured(flown, tmp_path):
    res = _fly(f"replay://{flown / 'device.mcap'}?speed=max", tmp_path / "replay", "--no-record")
    assert res.exit_code == 0, res.output
    assert _rows(tmp_path / "replay" / "cycles.csv") == _rows(flown / "cycles.csv")
    assert _rows(tmp_path / "replay" / "device_cycles.csv") == _rows(flown / "device_cycles.csv")
    assert not (tmp_path / "replay" / "device.mcap").exists()


def test_a_replay_of_another_mission_is_refused_in_one_line(flown, tmp_path):
    res = _fly(f"replay://{flown / 'device.mcap'}?speed=max", tmp_path / "other", "--no-record",
               mission="speed:0.35")
    assert res.exit_code != 0
    assert "Traceback" not in res.output
    error = [ln for ln in res.output.splitlines() if ln.startswith("Error:")]
    assert len(error) == 1, res.output
    assert "device.mcap" in error[0] and "fly the closed loop it was recorded with" in error[0]
