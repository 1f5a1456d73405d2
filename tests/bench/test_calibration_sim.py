"""`finbench calibrate` against real fin-sim: the simulated fixture answers, and a device without it prompts."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench import calibration as cal
from bench.transport import fin_sim_path
from domain.channels import CHANNELS, FIELDS
from domain.materials import MATERIALS_DIR

pytestmark = pytest.mark.usefixtures("fin_sim")

ROOT = Path(__file__).resolve().parents[2]
FITTED = ("stroke_pot", "pitch_pot", "load_x", "load_y", "load_z")


def board_truth(material: str, seed: int) -> dict[str, list[float]]:
    """The simulated board's hidden true gains (relative to nominal) and offsets (counts) per ADC channel."""
    out = subprocess.run([str(fin_sim_path()), "--material", material, "--materials-dir", str(MATERIALS_DIR),
                          "--seed", str(seed), "--board-truth"], capture_output=True, text=True, check=True).stdout
    return json.loads(out)


def true_scaling(truth: dict[str, list[float]]) -> dict[str, tuple[float, float]]:
    """Channel -> (true units per count, true zero in counts): counts = zero + value / per_count * gain + offset."""
    return {c.field: (c.per_count / truth["gain"][i], c.zero_counts + truth["offset_counts"][i])
            for i, c in enumerate(CHANNELS)}


def calibrate(tmp_path: Path, device: str, **kw: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", "calibrate", "--device", device, "--out",
                           str(tmp_path / "cals")], cwd=ROOT, capture_output=True, text=True, timeout=120,
                          **kw)  # type: ignore[call-overload]


@pytest.mark.parametrize("seed", [1, 3])
def test_fixture_calibration_recovers_the_boards_hidden_gains(tmp_path: Path, seed: int) -> None:
    r = calibrate(tmp_path, f"sim://pdms-1-10?seed={seed}")
    assert r.returncode == 0, r.stderr
    assert "simulated fixture" in r.stdout and "residual" in r.stdout
    files = list((tmp_path / "cals").glob("calibration-*Z.json"))
    assert len(files) == 1
    fitted, nominal = cal.load(files[0]), cal.nominal()
    assert fitted.notes["fixture"] == "simulated" and fitted.device_id == "sim-pdms-1-10"
    truth = true_scaling(board_truth("pdms-1-10", seed))
    fit_err = np.array([fitted.channels[n].gain / truth[n][0] - 1 for n in FITTED])
    nom_err = np.array([nominal.channels[n].gain / truth[n][0] - 1 for n in FITTED])
    assert np.all(np.abs(fit_err) < 0.0015)  # within 0.15 % of the hidden gain, each channel
    assert np.sqrt(np.mean(fit_err**2)) < np.sqrt(np.mean(nom_err**2)) / 3  # the board errs by ~0.3 % per channel
    for pot in ("stroke_pot", "pitch_pot"):  # backlash cancelled by the up-and-down sweep: the true zero
        assert abs(fitted.channels[pot].offset - truth[pot][1]) < 2.0
        assert 0.1 < fitted.channels[pot].residual_rms < 0.3  # the 0.4 deg dead band shows as +/-0.2 deg
    for current in ("stroke_current", "pitch_current"):  # motors unpowered: no quiescent current in the zero
        assert abs(fitted.channels[current].offset - truth[current][1]) < 15.0


def test_a_device_without_the_fixture_prompts_the_technician(tmp_path: Path) -> None:
    # fin-sim --no-fixture answers SIM_FIXTURE as the real controller does (NACK UNKNOWN_COMMAND), on a serial path
    sim = subprocess.Popen([str(fin_sim_path()), "--material", "rigid", "--materials-dir", str(MATERIALS_DIR),
                            "--no-fixture"], stdout=subprocess.PIPE, text=True)
    try:
        assert sim.stdout is not None
        port = sim.stdout.readline().split()[1]
        r = calibrate(tmp_path, port, input="\n" * 40)  # Enter at every prompt, nothing set: nothing to fit
    finally:
        sim.kill()
        sim.wait()
    assert "set the stroke to -45 deg, moving up to it from below, then press Enter" in r.stdout
    assert "simulated fixture" not in r.stdout
    assert r.returncode != 0 and "were the reference points really set" in r.stderr
    assert not list((tmp_path / "cals").glob("*.json"))


def test_procedure_fit_cancels_backlash_and_linear_drift() -> None:
    points = cal.procedure()
    gain, zero, half_band, drift_per_point = 270 / 65536 * 1.004, 32790.0, 0.2, 3.0
    counts = []
    for i, pt in enumerate(points):
        row = dict.fromkeys(FIELDS, 32768.0)
        if pt.approach:  # the pot lags behind by half the dead band in the direction of travel
            row[pt.channel] = zero + (pt.reference - pt.approach * half_band) / gain
        elif pt.channel.startswith("load"):
            row[pt.channel] = zero + pt.reference / (20 / 65536) + drift_per_point * i  # drifting zero
        counts.append(row)
    fitted = cal.fit_points(points, counts)
    # backlash leaves only a bias of (half band)^2 / var(reference) = 3e-5 in the gain (noise in the counts)
    assert fitted.channels["stroke_pot"].gain == pytest.approx(gain, rel=1e-4)
    assert fitted.channels["stroke_pot"].offset == pytest.approx(zero, abs=1e-3)
    assert fitted.channels["stroke_pot"].residual_rms == pytest.approx(half_band, rel=1e-4)
    assert fitted.channels["load_x"].gain == pytest.approx(20 / 65536, rel=1e-5)  # the drift cancels to 2nd order
    assert [p.channel for p in points].count("load_y") == 5 and points[-1].channel == "current"
