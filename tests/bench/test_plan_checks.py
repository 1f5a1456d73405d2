"""Planned campaigns that can measure nothing are refused before anything runs, and `finbench status` tells an
unfinished planned campaign from a finished one (bench.planner.check_plan / finished; found by an outside review)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

BASE = """
[campaign]
id = "plan-check"
material = "rigid"
fin_id = "t"
operator = "test"
device = "sim://rigid?seed=1&speed=max"
[sampling]
sample_rate_hz = 200
block_samples = 20
[tare]
samples = 100
[gait]
cycles = 10
rest_s = 0.2
settle_s = 0.1
[grid]
stroke_amplitude_deg = {stroke}
pitch_amplitude_deg = [15]
frequency_hz = {freq}
stroke_pitch_offset_deg = [-22.5]
directions = ["forward"]
[attainable]
policy = "skip"
[plan]
strategy = "{strategy}"
{plan}
"""


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], capture_output=True, text=True, cwd=cwd,
                          stdin=subprocess.DEVNULL, timeout=300)


def _write(tmp_path: Path, name: str, **kw: str) -> Path:
    p = tmp_path / name
    p.write_text(BASE.format(**kw))
    return p


def _refused(r: subprocess.CompletedProcess[str], *words: str) -> None:
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    line = [x for x in r.stderr.splitlines() if x.startswith("Error:")]
    assert len(line) == 1 and all(w in line[0] for w in words), r.stderr


def test_a_plan_with_no_candidate_gait_is_refused_by_check_and_run(tmp_path):
    # one gait, outside Eq. 1 (55 deg at 2 Hz), policy skip: nothing the planner could choose
    toml = _write(tmp_path, "none.toml", stroke="[55]", freq="[2.0]", strategy="adaptive", plan="")
    _refused(finbench("campaign", "check", str(toml), cwd=tmp_path), "no candidate gaits", "policy")
    _refused(finbench("run", str(toml), "--out", "out", "--yes", cwd=tmp_path), "no candidate gaits")
    assert not (tmp_path / "out").exists()


def test_an_hours_budget_below_one_gait_is_refused(tmp_path):
    toml = _write(tmp_path, "hrs.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="random",
                  plan="budget_hours = 0.001\nbudget_gaits = 3")
    _refused(finbench("campaign", "check", str(toml), cwd=tmp_path), "plan.budget_hours", "less than one gait")
    _refused(finbench("run", str(toml), "--out", "out", "--yes", cwd=tmp_path), "plan.budget_hours")
    assert not (tmp_path / "out").exists()


def test_status_tells_an_unfinished_planned_campaign_from_a_finished_one(tmp_path):
    toml = _write(tmp_path, "rnd.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="random",
                  plan="budget_gaits = 2")
    r = finbench("run", str(toml), "--out", "out", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    done = finbench("status", "out", cwd=tmp_path)
    assert done.returncode == 0 and "campaign complete" in done.stdout and "not finished" not in done.stdout
    # the process killed after its last gait was journaled done, before the planner's stop record: every chosen
    # gait is done, yet the campaign has not ended (the crash point a kill -9 leaves)
    journal = tmp_path / "out" / "journal.jsonl"
    lines = journal.read_text().splitlines()
    keep = [x for x in lines if not (json.loads(x).get("type") == "plan" and json.loads(x).get("event") == "stop")]
    assert len(keep) == len(lines) - 1
    journal.write_text("\n".join(keep) + "\n")
    cut = finbench("status", "out", cwd=tmp_path)
    assert "campaign not finished" in cut.stdout and "all gaits done" not in cut.stdout, cut.stdout
    assert "finbench resume out" in cut.stdout


def test_check_of_a_planned_campaign_gives_the_budget_estimate_not_the_whole_tables(tmp_path):
    toml = _write(tmp_path, "rnd.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="random",
                  plan="budget_gaits = 2")
    r = finbench("campaign", "check", str(toml), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "a table of 4 gaits for the random plan to choose from" in r.stdout
    assert "estimated tank time" not in r.stdout and "plan random: up to 2 of the 4 candidate gaits" in r.stdout


def test_a_budget_on_a_table_campaign_is_refused_not_ignored(tmp_path):
    toml = _write(tmp_path, "tbl.toml", stroke="[15]", freq="[1.0]", strategy="table", plan="budget_gaits = 5")
    _refused(finbench("campaign", "check", str(toml), cwd=tmp_path), "plan.budget_gaits", "strategy 'adaptive'")


def test_junit_of_an_unfinished_planned_campaign_lists_the_remaining_budget(tmp_path):
    import xml.etree.ElementTree as ET

    toml = _write(tmp_path, "rnd.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="random",
                  plan="budget_gaits = 3")
    assert finbench("run", str(toml), "--out", "out", "--yes", cwd=tmp_path).returncode == 0
    journal = tmp_path / "out" / "journal.jsonl"
    lines = journal.read_text().splitlines()
    # cut the journal after the first measured gait (the crash point of a kill -9): 2 of the budget left
    recs = [json.loads(x) for x in lines]
    first = next(i for i, r in enumerate(recs) if r.get("type") == "plan" and r.get("event") == "measured")
    journal.write_text("\n".join(lines[:first + 1]) + "\n")
    r = finbench("status", "out", "--junit", "j.xml", cwd=tmp_path)
    root = ET.parse(tmp_path / "j.xml").getroot()
    suite = root if root.tag == "testsuite" else root.find("testsuite")
    props = {p.get("name"): p.get("value") for p in suite.iter("property")}
    names = [c.get("name") for c in suite.iter("testcase")]
    assert props["complete"] == "false" and "remaining budget (2 gaits)" in names, (names, r.stdout)
    left = next(c for c in suite.iter("testcase") if c.get("name") == "remaining budget (2 gaits)")
    assert left.find("skipped").get("type") == "not_run"
    import xmlschema

    xmlschema.XMLSchema(Path(__file__).with_name("data") / "junit-10.xsd").validate(tmp_path / "j.xml")


def test_an_adaptive_seed_design_as_large_as_the_budget_is_refused(tmp_path):
    # 4 candidates, budget 3, the default seed design of 24: every gait would be the seed design's, none chosen
    toml = _write(tmp_path, "seed.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="adaptive",
                  plan="budget_gaits = 3")
    _refused(finbench("campaign", "check", str(toml), cwd=tmp_path), "plan.seed_gaits = 24", "budget of 3 gaits")
    _refused(finbench("run", str(toml), "--out", "out", "--yes", cwd=tmp_path), "plan.seed_gaits")
    assert not (tmp_path / "out").exists()
    ok = _write(tmp_path, "ok.toml", stroke="[15, 25]", freq="[1.0, 1.5]", strategy="adaptive",
                plan="budget_gaits = 3\nseed_gaits = 2")
    assert finbench("campaign", "check", str(ok), cwd=tmp_path).returncode == 0
