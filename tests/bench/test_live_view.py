"""Live view and `finbench view`: series in units from raw samples, and a real .rrd written without a display."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.calibration import nominal
from bench.live_view import series
from protocol.messages import SAMPLE_DTYPE
from tests.domain.test_recording import _blocks, _record


def test_series_in_units() -> None:
    rows = np.zeros(3, SAMPLE_DTYPE)
    rows["stroke_pot"] = 32768 + 65536 // 270 * 10  # ~10 deg
    rows["cmd_stroke"] = 1000
    rows["load_x"] = 32768 + 3277  # ~1 N
    rows["stroke_current"] = 32768 + 6554  # ~1 A
    rows["pitch_current"] = 32768
    rows["supply"] = 49648  # ~5 V
    s = series(rows, nominal())
    assert np.allclose(s["stroke/commanded"], 10.0)
    assert np.allclose(s["stroke/measured"], 10.0, atol=0.05)
    assert np.allclose(s["force/thrust"], 1.0, atol=1e-3)
    assert np.allclose(s["power"], 5.0 * 1.0, atol=0.01)
    tared = series(rows, nominal(), tare=(32768 + 3277, 32768, 32768))
    assert np.allclose(tared["force/thrust"], 0.0)


def test_view_saves_an_rrd_without_a_display(tmp_path: Path) -> None:
    done, _ = _record(tmp_path, _blocks(30))
    out = tmp_path / "v.rrd"
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "bench", "view", str(done.path), "--save", str(out)], cwd=root,
                       capture_output=True, text=True, timeout=120, env=env)
    assert r.returncode == 0, r.stderr
    data = out.read_bytes()
    assert data[:4] == b"RRF2" and len(data) > 10_000
    # read it back as a viewer would: every series, one row per sample, in units, on the device-time axis
    from rerun.chunk import RrdReader

    from domain.recording.reader import read_recording

    chunks = {c.entity_path: c for c in RrdReader(out).stream().to_chunks()}
    rec = read_recording(done.path, validate=True)
    tare = rec.messages["/fin/tare"][-1]
    expected = series(rec.sample_rows().astype(SAMPLE_DTYPE), nominal(), (tare.offset_x, tare.offset_y, tare.offset_z))
    assert {f"/{k}" for k in expected} | {"/events"} <= set(chunks)
    for name in ("force/thrust", "stroke/measured", "power"):
        batch = chunks[f"/{name}"].to_record_batch()
        values = np.array([v[0] for v in batch.column("Scalars:scalars").to_pylist()])
        assert np.allclose(values, expected[name], rtol=1e-6, atol=1e-9), name
        t_ns = batch.column("device_time").cast("int64").to_numpy()
        assert len(t_ns) == 30 * 20 and np.all(np.diff(t_ns) == 1_000_000)  # 1 kHz, one row per sample
    events = chunks["/events"].to_record_batch()
    assert "GAIT_STARTED cycle 0" in str(events.to_pylist())


def test_view_of_a_damaged_file_is_one_clear_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap")
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "bench", "view", str(bad)], cwd=root, capture_output=True, text=True,
                       timeout=60)
    assert r.returncode != 0 and "bad.mcap" in r.stderr and "Traceback" not in r.stderr
