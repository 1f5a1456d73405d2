"""`campaign check`'s tank-time estimate (bench.estimate) against recorded campaigns' journals, and its model."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench import campaign as cp
from bench.cli_campaign import template_text
from bench.estimate import LOCKSTEP_BLOCKS, REALTIME_BLOCKS, duration, estimate, lockstep, rrd_bytes, size

ROOT = Path(__file__).resolve().parents[2]
RECORDED = sorted(p.parent for p in (ROOT / "recordings").glob("*/*/journal.jsonl"))


def recorded_device_s(directory: Path) -> tuple[cp.Campaign, float]:
    """The campaign copy and its journal's device time: samples (received + lost) of each done gait / rate."""
    c = cp.load(directory / "campaign.toml")
    latest: dict[str, dict] = {}
    for line in (directory / "journal.jsonl").read_text().splitlines():
        record = json.loads(line)
        if record["type"] == "gait":
            latest[record["gait_id"]] = record
    done = [r for r in latest.values() if r["state"] == "done"]
    assert len(done) == len(latest)
    return c, sum(r["samples"] + r["samples_lost"] for r in done) / c.sample_rate_hz


@pytest.mark.parametrize("directory", RECORDED, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_estimate_is_within_5_percent_of_a_recorded_campaign(directory: Path) -> None:
    c, recorded = recorded_device_s(directory)
    est = estimate(c, cp.plan(c))
    assert abs(est.device_s / recorded - 1) < 0.05, (est.device_s, recorded)
    assert abs(est.samples - recorded * c.sample_rate_hz) < 0.05 * recorded * c.sample_rate_hz


def test_the_committed_samples_are_there() -> None:
    assert len(RECORDED) == 6  # grid and backward of each material (recordings/README.md)
    errors = []
    for d in RECORDED:
        c, recorded = recorded_device_s(d)
        errors.append(estimate(c, cp.plan(c)).device_s / recorded - 1)
    print("estimate error per recorded campaign:", ", ".join(f"{100 * e:+.2f} %" for e in errors))
    assert max(map(abs, errors)) < 0.03  # measured: -1.1 % (12-gait grid), -2.4 % (4-gait backward)


def test_the_model_term_by_term() -> None:
    text = template_text().replace("device = \"sim://pdms-1-10?seed=1&speed=max\"", "device = \"/dev/ttyACM0\"")
    c = cp.parse(text, "t.toml")
    steps = cp.plan(c)
    real = estimate(c, steps)  # a serial port: real time
    assert not lockstep(c.device) and lockstep("sim://rigid?speed=max") and lockstep("sim://rigid?speed=4")
    assert not lockstep("sim://rigid?speed=1")
    block = c.block_samples / c.sample_rate_hz
    per_gait = c.rest_s + c.tare_samples / c.sample_rate_hz + c.settle_s + REALTIME_BLOCKS * block
    cycles = sum((c.cycles + 1.0) / s.gait.frequency_hz for s in steps)
    assert real.device_s == pytest.approx(len(steps) * per_gait + cycles)
    sim = estimate(c, steps, "sim://pdms-1-10?speed=max")
    assert sim.device_s - real.device_s == pytest.approx(len(steps) * (LOCKSTEP_BLOCKS - REALTIME_BLOCKS) * block)
    # the figure for the default table: about 3 h of device time (3.0 h measured, docs/reliability.md)
    assert 2.8 * 3600 < sim.device_s < 3.1 * 3600
    # policy skip: skipped gaits take no time; tare once: one tare
    skip = cp.parse(text.replace('policy = "run"', 'policy = "skip"'), "t.toml")
    skipped = estimate(skip, cp.plan(skip))
    assert skipped.gaits == sum(s.action != "skip" for s in cp.plan(skip)) < len(steps)
    once = cp.parse(text.replace('policy = "every_gait"', 'policy = "once"'), "t.toml")
    assert estimate(once, cp.plan(once)).tare_s == pytest.approx(c.tare_samples / c.sample_rate_hz)


def test_words() -> None:
    assert duration(11160) == "3 h 06 min" and duration(95) == "1 min 35 s" and duration(12.34) == "12.3 s"
    assert size(45e6) == "45 MB" and size(4.8e6) == "4.8 MB" and size(820) == "820 B"
    assert rrd_bytes(1000) > 0


def test_campaign_check_prints_the_estimate(tmp_path: Path) -> None:
    (tmp_path / "c.toml").write_text(template_text())
    r = subprocess.run([sys.executable, "-m", "bench", "campaign", "check", "c.toml"], cwd=tmp_path,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    c = cp.parse(template_text(), "c.toml")
    est = estimate(c, cp.plan(c))
    assert f"estimated tank time {duration(est.device_s)} for 864 gaits" in r.stdout
    assert "retries not included" in r.stdout
