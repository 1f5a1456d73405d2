"""Extraction of synthetic real MCAP recordings: values against known truth, and the hand-made bad cases."""

from __future__ import annotations

import pytest

from analysis.extract import Settings, extract_gait
from domain.recording.reader import RecordingError, read_recording
from tests.analysis.recording_factory import write_gait


def test_clean_gait_values_match_truth(tmp_path):
    path = write_gait(tmp_path, thrust=0.8, power_current=1.2, tare_offset_n=0.05)
    rows = extract_gait(read_recording(path))
    g = rows.gait
    assert g["flags"] == ""
    assert g["cycles_used"] == 5
    assert [c["cycle"] for c in rows.cycles if c["used"]] == [4, 5, 6, 7, 8]
    assert g["thrust_n"] == pytest.approx(0.8, abs=0.01)  # the 0.05 N zero offset is removed by the tare
    assert g["power_w"] == pytest.approx(4.98 * 1.3, rel=0.01)
    assert g["truth_thrust_n"] == pytest.approx(0.8)
    assert g["measured_stroke_amplitude_deg"] == pytest.approx(30, abs=0.5)
    assert g["measured_phase_offset_deg"] == pytest.approx(22.5, abs=1.0)
    assert g["thrust_std_n"] < 0.01
    assert len(rows.histories["bin"]) == 6 * 100  # five used cycles and their mean


def test_dropped_block_is_flagged(tmp_path):
    rows = extract_gait(read_recording(write_gait(tmp_path, drop_block=200)))
    assert "sample_gap" in rows.gait["flags"].split(",")


def test_nine_cycles_is_flagged(tmp_path):
    path = write_gait(tmp_path, cycles=10, cycles_run=9)
    rows = extract_gait(read_recording(path))
    flags = rows.gait["flags"].split(",")
    assert "short_cycles" in flags and "cycle_mismatch" in flags
    assert rows.gait["cycles_used"] == 5  # cycles 4-8 are all there
    rows = extract_gait(read_recording(path), Settings(keep=(4, 10)))
    assert rows.gait["cycles_used"] == 6 and "short_cycles" in rows.gait["flags"]


def test_saturated_load_cell_is_flagged(tmp_path):
    rows = extract_gait(read_recording(write_gait(tmp_path, saturate=True)))
    assert "saturated" in rows.gait["flags"].split(",")


def test_amplitude_short_of_command_is_flagged(tmp_path):
    path = write_gait(tmp_path, stroke=30.0)
    rec = read_recording(path)
    rec.gait["stroke_amplitude_deg"] = 55.0  # commanded far more than the fin reached
    assert "amplitude_short" in extract_gait(rec).gait["flags"].split(",")


def test_truncated_recording_is_refused_then_recoverable(tmp_path):
    path = write_gait(tmp_path)
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(RecordingError, match="truncated"):
        read_recording(cut)
    rec = read_recording(cut, recover=True)
    assert 0 < len(rec.index) < len(read_recording(path).index)
