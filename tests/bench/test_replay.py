"""Replay end to end: the committed sample recordings through `finbench run --device replay://`, a pty, extraction."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader

from bench.transport import TransportError, open_link
from domain.materials import MATERIALS
from domain.recording.reader import read_recording

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "recordings"
CAMPAIGNS = sorted(p.parent for p in SAMPLES.glob("*/*/journal.jsonl"))
BUDGET_BYTES = int(7.5 * 1024 * 1024)  #: recordings/README.md (6 MiB before format 2 added /fin/calibrated)


def finbench(*args: str, cwd: Path = ROOT, timeout: float = 300) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def replay_run(source: Path, out: Path, device: str, campaign: Path | None = None) -> subprocess.CompletedProcess[str]:
    return finbench("run", str(campaign or source / "campaign.toml"), "--out", str(out), "--device", device, "--yes")


def assert_same_recordings(original: Path, replayed: Path) -> int:
    """Every gait file: the same decoded samples, events, tare, truth and link statistics. Returns the gait count."""
    files = sorted(original.glob("*.mcap"))
    assert files and sorted(p.name for p in replayed.glob("*.mcap")) == [p.name for p in files]
    for path in files:
        a, b = read_recording(path), read_recording(replayed / path.name)
        assert len(a.index) > 1000, path
        assert np.array_equal(a.index, b.index) and np.array_equal(a.t_us, b.t_us), path
        for name in a.raw:
            assert np.array_equal(a.raw[name], b.raw[name]), (path, name)
        assert a.events == b.events and a.truth == b.truth and a.tare == b.tare, path
        assert a.link == b.link, path  # no sequence gaps or decoder errors the original did not have
        assert a.gait == b.gait, path
    return len(files)


def test_sample_recordings_exist_within_budget() -> None:
    materials = {p.parent.name for p in CAMPAIGNS}
    assert materials == set(MATERIALS)
    size = sum(p.stat().st_size for p in SAMPLES.rglob("*") if p.is_file())
    assert size < BUDGET_BYTES, f"recordings/ is {size / 1e6:.1f} MB, over its budget"
    gaits = [read_recording(p).gait for p in SAMPLES.glob("*/*/*.mcap")]
    assert any(g["direction"] == "backward" for g in gaits)
    assert any(not g["attainable"] for g in gaits) and any(g["attainable"] for g in gaits)


def test_sample_recordings_are_foxglove_readable() -> None:
    """Summary with statistics, protobuf schemas for every channel, and a message count per channel."""
    for path in sorted(SAMPLES.glob("*/*/*.mcap"))[:6]:
        with open(path, "rb") as fh:
            summary = make_reader(fh).get_summary()
        assert summary is not None and summary.statistics is not None
        assert all(s.encoding == "protobuf" and s.data for s in summary.schemas.values())
        topics = {c.topic for c in summary.channels.values()}
        assert {"/fin/samples", "/raw/rx", "/raw/tx"} <= topics


def test_sample_recording_opens_in_rerun(tmp_path: Path) -> None:
    path = sorted(SAMPLES.glob("rigid/grid/*.mcap"))[0]
    rrd = tmp_path / "view.rrd"
    r = finbench("view", str(path), "--save", str(rrd))
    assert r.returncode == 0, r.stderr
    assert rrd.stat().st_size > 10_000


@pytest.mark.parametrize("campaign", CAMPAIGNS, ids=lambda p: f"{p.parent.name}-{p.name}")
def test_replayed_campaign_gives_the_same_recordings_and_dataset(tmp_path: Path, campaign: Path) -> None:
    out = tmp_path / "replayed"
    r = replay_run(campaign, out, f"replay://{campaign}?speed=max")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "campaign complete" in r.stdout
    n = assert_same_recordings(campaign, out)
    for src, dst in ((campaign, tmp_path / "ds-original"), (out, tmp_path / "ds-replayed")):
        e = finbench("extract", str(src), "-o", str(dst))
        assert e.returncode == 0, e.stderr[-2000:]
    # the same data; only when it was recorded differs (start_time, and the run key "CAMPAIGN_ID DATE" from it)
    when = ["run", "start_time"]
    a = pd.read_parquet(tmp_path / "ds-original" / "gaits.parquet").sort_values("gait_id").reset_index(drop=True)
    b = pd.read_parquet(tmp_path / "ds-replayed" / "gaits.parquet").sort_values("gait_id").reset_index(drop=True)
    assert len(a) == n and a["thrust_n"].notna().all()
    assert all(r.startswith(f"{c} ") for df in (a, b) for r, c in zip(df.run, df.campaign_id, strict=True))
    pd.testing.assert_frame_equal(a.drop(columns=when), b.drop(columns=when))
    for table in ("cycles", "histories"):
        ca = pd.read_parquet(tmp_path / "ds-original" / f"{table}.parquet").drop(columns=["run"])
        cb = pd.read_parquet(tmp_path / "ds-replayed" / f"{table}.parquet").drop(columns=["run"])
        assert ca.groupby("gait_id").size().to_dict() == cb.groupby("gait_id").size().to_dict()
        pd.testing.assert_frame_equal(ca, cb)


def test_one_file_at_speed_1_gives_the_same_samples(tmp_path: Path) -> None:
    campaign = SAMPLES / "pdms-1-10" / "backward"
    first = sorted(campaign.glob("*.mcap"))[0]
    one = tmp_path / "one"
    one.mkdir()
    (one / first.name).symlink_to(first)
    text = (campaign / "campaign.toml").read_text()
    cfg = tmp_path / "c.toml"
    # the same campaign, cut down to the first gait (1.25 Hz, stroke 32.5)
    cfg.write_text(text.replace("stroke_amplitude_deg = [32.5, 55]", "stroke_amplitude_deg = [32.5]")
                   .replace("frequency_hz = [1.25, 2.0]", "frequency_hz = [1.25]"))
    r = replay_run(campaign, tmp_path / "out", f"replay://{first}?speed=1", cfg)
    assert r.returncode == 0, r.stderr[-2000:]
    assert_same_recordings(one, tmp_path / "out")


def _campaign_variant(tmp_path: Path, old: str, new: str) -> Path:
    src = SAMPLES / "rigid" / "backward" / "campaign.toml"
    text = src.read_text()
    assert old in text
    path = tmp_path / "variant.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize(("old", "new", "expect"), [
    ("stroke_amplitude_deg = [32.5, 55]", "stroke_amplitude_deg = [32.5, 40]", "which is not in the recording"),
    ("frequency_hz = [1.25, 2.0]", "frequency_hz = [2.0]", "only in recorded order"),
    ("cycles = 10", "cycles = 8", "which is not in the recording"),
    ("sample_rate_hz = 200", "sample_rate_hz = 250", "the recording was made with 200 Hz"),
])
def test_a_gait_the_recording_does_not_hold_is_one_clear_line(tmp_path: Path, old: str, new: str,
                                                              expect: str) -> None:
    source = SAMPLES / "rigid" / "backward"
    r = replay_run(source, tmp_path / "out", f"replay://{source}?speed=max", _campaign_variant(tmp_path, old, new))
    if "Hz" in expect:  # refused at connect (CONFIGURE): one line and nothing written, as any start failure (issue 20)
        errors = [line for line in r.stderr.splitlines() if line.startswith("Error:")]
        assert r.returncode == 1 and not (tmp_path / "out").exists(), r.stderr[-2000:]
        assert len(errors) == 1 and expect in errors[0] and f"replay://{source}" in errors[0], r.stderr[-2000:]
        return
    # a refusal halts the campaign like a device that refuses: exit 2, a resumable journal, one line saying why
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("campaign halted:")]
    assert len(errors) == 1 and expect in errors[0] and f"replay://{source}" in errors[0], r.stderr[-2000:]
    if "Hz" not in expect:
        assert "f1.250_s40" in errors[0] or "f2.000_s32.5" in errors[0] or "(8 cycles)" in errors[0]


def test_host_that_waits_for_more_than_the_recording_holds_gets_a_clear_line(tmp_path: Path) -> None:
    source = SAMPLES / "rigid" / "backward"
    cfg = _campaign_variant(tmp_path, "rest_s = 0.5", "rest_s = 3.0")
    r = replay_run(source, tmp_path / "out", f"replay://{source}?speed=max&stall_s=1", cfg)
    assert r.returncode == 2
    errors = [line for line in r.stderr.splitlines() if line.startswith("campaign halted:")]
    assert len(errors) == 1 and "did not send TARE" in errors[0] and "g0000_" in errors[0], r.stderr[-2000:]


@pytest.mark.parametrize(("url", "expect"), [
    ("replay:///no/such/dir", "no such recording"),
    (f"replay://{SAMPLES}/campaigns", "not a campaign directory"),
    (f"replay://{SAMPLES}/rigid/grid?sped=2", "unknown option 'sped'"),
    (f"replay://{SAMPLES}/rigid/grid?speed=-1", "bad speed '-1'"),
    (f"replay://{SAMPLES}/README.md", "not a recording"),
])
def test_bad_replay_urls_are_one_line(url: str, expect: str) -> None:
    with pytest.raises(TransportError, match=expect) as info:
        open_link(url)
    assert "\n" not in str(info.value)


def test_pty_replay_serves_the_same_bytes_to_the_runner(tmp_path: Path) -> None:
    source = SAMPLES / "pdms-1-20" / "backward"
    server = subprocess.Popen([sys.executable, "-m", "bench", "replay", str(source), "--speed", "max"], cwd=ROOT,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert server.stdout is not None
        line = server.stdout.readline()
        assert line.startswith("PORT /dev/"), line
        port = line.split()[1]
        r = replay_run(source, tmp_path / "out", port)
        assert r.returncode == 0, r.stderr[-2000:]
        assert_same_recordings(source, tmp_path / "out")
        # a second session on the same port starts the recording again; a wrong gait is refused with NACK
        bad = _campaign_variant(tmp_path, "stroke_amplitude_deg = [32.5, 55]", "stroke_amplitude_deg = [40]")
        r = replay_run(source, tmp_path / "bad", port, bad)
        assert r.returncode == 2 and "refused SET_GAIT: OUT_OF_RANGE" in r.stderr + r.stdout
    finally:
        server.terminate()
        _, err = server.communicate(timeout=10)
    refusals = [line for line in err.splitlines() if line.startswith("refused: replay://")]
    assert len(refusals) == 1 and "f1.250_s40_p32_o-22.5_bwd" in refusals[0], err


def test_recorded_material_for_the_campaign_check() -> None:
    from bench.transport.replay import recorded_material

    assert recorded_material(f"replay://{SAMPLES}/pdms-1-20/grid") == "pdms-1-20"
    assert recorded_material(f"replay://{sorted(SAMPLES.glob('rigid/backward/*.mcap'))[0]}") == "rigid"
    assert recorded_material("replay:///no/such/dir") is None
