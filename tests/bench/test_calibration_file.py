"""Calibration model: nominal scaling, line fits with residuals, dated files, the age check."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import numpy as np
import pytest

from bench import calibration as cal
from domain.channels import FIELDS

NOW = dt.datetime(2025, 3, 1, 12, 0, tzinfo=dt.UTC)


def test_nominal_matches_the_sensor_board() -> None:
    n = cal.nominal()
    assert n.is_nominal and set(n.channels) == set(FIELDS)
    assert n.channels["stroke_pot"].to_units(32768 + 65536 / 270 * 10) == pytest.approx(10.0)
    assert n.channels["supply"].to_units(65536) == pytest.approx(6.6)
    assert n.to_dict()["channels"]["load_x"]["offset"] == 32768.0


def test_fit_recovers_gain_and_offset_and_reports_residuals() -> None:
    counts = np.array([20000.0, 32800.0, 45600.0])
    refs = (counts - 32800.0) * 0.0042
    c = cal.fit_channel("stroke_pot", counts, refs)
    assert c.gain == pytest.approx(0.0042) and c.offset == pytest.approx(32800.0) and c.residual_rms < 1e-9
    noisy = cal.fit_channel("stroke_pot", counts, refs + np.array([0.1, -0.2, 0.1]))
    assert noisy.residual_rms > 0.05
    with pytest.raises(cal.CalibrationError, match="two distinct"):
        cal.fit_channel("load_x", np.array([1.0, 1.0]), np.array([0.0, 1.0]))


def test_save_load_round_trip_and_age(tmp_path: Path) -> None:
    made = cal.Calibration(cal.nominal().channels, "", NOW.isoformat(), "dev-1")
    path = cal.save(made, tmp_path, NOW)
    assert path.name == "calibration-20250301T120000Z.json"
    back = cal.load(path)
    assert back.channels == made.channels and back.source == str(path) and not back.is_nominal
    assert cal.check_age(back, NOW + dt.timedelta(days=10), 30, "refuse") is None
    warning = cal.check_age(back, NOW + dt.timedelta(days=40), 30, "warn")
    assert warning is not None and "40.0 days old" in warning
    with pytest.raises(cal.CalibrationError, match="days old"):
        cal.check_age(back, NOW + dt.timedelta(days=40), 30, "refuse")
    with pytest.raises(cal.CalibrationError, match="exists"):
        cal.save(made, tmp_path, NOW)


@pytest.mark.parametrize("gain", ["big", float("nan"), float("inf"), 0, True, None])
def test_a_channel_without_a_usable_gain_is_refused_by_name(tmp_path: Path, gain: object) -> None:
    import json

    path = cal.save(cal.Calibration(cal.nominal().channels, "", NOW.isoformat(), "dev-1"), tmp_path, NOW)
    # "big" was a traceback in `finbench run`, nan a campaign of nan N
    doc = json.loads(path.read_text())
    doc["channels"]["load_x"]["gain"] = gain
    path.write_text(json.dumps(doc))
    with pytest.raises(cal.CalibrationError, match=r"channel\(s\) load_x without a finite non-zero gain and a finite "
                                                   r"offset; run `finbench calibrate` again"):
        cal.load(path)


def test_bad_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(cal.CalibrationError, match="no such calibration file"):
        cal.load(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{}")
    with pytest.raises(cal.CalibrationError, match="not a finbench calibration file"):
        cal.load(bad)
