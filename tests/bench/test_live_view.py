"""Live view and `finbench view`: series in units from raw samples, and a real .rrd written without a display."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from bench.calibration import nominal
from bench.live_view import PANELS, series
from domain.recording.reader import read_recording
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
    assert np.allclose(s["stroke_deg/commanded"], 10.0)
    assert np.allclose(s["stroke_deg/measured"], 10.0, atol=0.05)
    assert np.allclose(s["force_n/thrust"], 1.0, atol=1e-3)
    assert np.allclose(s["power_w/electrical"], 5.0 * 1.0, atol=0.01)
    tared = series(rows, nominal(), tare=(32768 + 3277, 32768, 32768))
    assert np.allclose(tared["force_n/thrust"], 0.0)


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

    chunks = {c.entity_path: c for c in RrdReader(out).stream().to_chunks() if not c.is_static}
    rec = read_recording(done.path, validate=True)
    tare = rec.messages["/fin/tare"][-1]
    expected = series(rec.sample_rows().astype(SAMPLE_DTYPE), nominal(), (tare.offset_x, tare.offset_y, tare.offset_z))
    assert {f"/{k}" for k in expected} | {"/events"} <= set(chunks)
    for name in ("force_n/thrust", "stroke_deg/measured", "power_w/electrical"):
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


def _blueprint_views(rrd: Path) -> dict[str, dict]:
    """The .rrd's blueprint store, read back: view id -> class, name, origin and contents queries."""
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    (store,) = reader.blueprints()
    views: dict[str, dict] = {}
    for chunk in reader.stream(store=store).to_chunks():
        path = str(chunk.entity_path)
        if not path.startswith("/view/"):
            continue
        vid = path.split("/")[2]
        for row in chunk.to_record_batch().to_pylist():
            v = views.setdefault(vid, {})
            for key, value in row.items():
                if key.startswith(("ViewBlueprint:", "ViewContents:")) and value is not None:
                    v[key.split(":")[1]] = value[0] if key != "ViewContents:query" else value
    return views


def _entities(rrd: Path) -> dict[str, dict[str, list]]:
    """The recording store: entity path -> component column -> values (all rows)."""
    from rerun.chunk import RrdReader

    out: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(rrd).stream().to_chunks():
        cols = out.setdefault(str(chunk.entity_path), {})
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            cols.setdefault(name, []).extend(batch.column(name).to_pylist())
    return out


def test_view_of_a_campaign_has_the_blueprint_with_units(tmp_path: Path) -> None:
    from tests.analysis.sim_campaign import run_campaign
    from tests.domain.test_recording_format import CAMPAIGN

    campaign = run_campaign(tmp_path / "c", CAMPAIGN)
    out = tmp_path / "campaign.rrd"
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "bench", "view", str(campaign), "--save", str(out)], cwd=root,
                       capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr
    views = _blueprint_views(out)
    entities = _entities(out)
    plots = {v["display_name"]: v for v in views.values() if v.get("class_identifier") == "TimeSeries"}
    assert set(plots) == set(PANELS)
    for name, (origin, unit) in PANELS.items():
        view = plots[name]
        assert view["space_origin"] == origin and f"({unit})" in name
        assert view["query"] == ["$origin/**"]
        inside = {p: c for p, c in entities.items() if p.startswith(origin + "/") and "Scalars:scalars" in c}
        assert inside, name
        for p, cols in inside.items():  # each series: units in its path and in its legend name
            assert origin.endswith("_" + unit.lower())
            assert f"({unit})" in str(cols.get("SeriesLines:names") or cols.get("SeriesPoints:names")), p
    for quantity in ("stroke", "pitch"):  # commanded and measured share one panel
        origin = PANELS[f"{quantity.capitalize()} (deg): commanded and measured"][0]
        assert {f"{origin}/commanded", f"{origin}/measured"} <= set(entities)
    logs = [v for v in views.values() if v.get("class_identifier") == "TextLog"]
    assert len(logs) == 1 and set(logs[0]["query"]) == {"/events", "/gait"}
    # the whole campaign on one timeline: both gaits, one after the other on the session's wall clock
    gaits = entities["/gait"]
    assert len([t for t in gaits["TextLog:text"] if t]) == 2
    stamps = entities["/stroke_deg/measured"]["time"]
    assert len(stamps) == sum(len(read_recording(p).index) for p in sorted(campaign.glob("*.mcap")))
    markers = [v for v in entities["/stroke_deg/events"]["Scalars:scalars"] if v]
    assert len(markers) >= 4  # GAIT_STARTED / GAIT_DONE ... of each gait, as points on the stroke panel


def test_run_view_saves_the_blueprint_and_events(tmp_path: Path) -> None:
    from tests.domain.test_recording_format import CAMPAIGN

    cfg = tmp_path / "c.toml"
    cfg.write_text(CAMPAIGN.replace("frequency_hz = [1.5, 2.0]", "frequency_hz = [2.0]"))
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    root = Path(__file__).resolve().parents[2]
    r = subprocess.run([sys.executable, "-m", "bench", "run", str(cfg), "--out", str(tmp_path / "d"), "--yes",
                        "--view"], cwd=root, capture_output=True, text=True, timeout=300, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    rrd = tmp_path / "d" / "live.rrd"
    names = {v.get("display_name") for v in _blueprint_views(rrd).values()}
    assert set(PANELS) <= names
    entities = _entities(rrd)
    assert ["GAIT_STARTED cycle 0"] in entities["/events"]["TextLog:text"]
    assert {"/stroke_deg/commanded", "/stroke_deg/measured", "/force_n/side", "/current_a/pitch"} <= set(entities)
