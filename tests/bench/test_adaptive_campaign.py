"""Adaptive campaigns on the real simulated bench (fin-sim): the planner chooses each gait, journals why, stops by
its rule, and kill -9 then `finbench resume` goes on with the sequence the planner derives from the measurements."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from analysis.planner.strategy import replay
from bench import campaign as cp
from bench import journal as jn
from bench.planner import Decision, Stop, plan_records
from domain.recording.writer import sha256_of

pytestmark = pytest.mark.usefixtures("fin_sim")

CAMPAIGN = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-a"
operator = "pytest"
device = "sim://pdms-1-10?seed=2&speed=max"
[gait]
cycles = 10
rest_s = 0.3
settle_s = 0.2
[grid]
stroke_amplitude_deg = [15, 32.5, 55]
pitch_amplitude_deg = [15, 32, 55]
frequency_hz = [1.0, 2.0]
stroke_pitch_offset_deg = [-22.5, 22.5]
directions = ["forward", "backward"]
[plan]
strategy = "adaptive"
budget_gaits = {budget}
seed_gaits = 4
seed = 5
{extra}
"""


def finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300)


def _campaign(tmp_path: Path, budget: int = 10, extra: str = "", name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(CAMPAIGN.format(budget=budget, extra=extra))
    return path


def _sequence(out: Path) -> list[str]:
    return [r["gait_id"] for r in plan_records(jn.read(out), "decision")]


def _check_replay(out: Path) -> None:
    """Every journaled decision is what a fresh planner derives from the journaled measurements, bit for bit."""
    state = jn.read(out)
    c = cp.load(out / "campaign.toml")
    decisions = plan_records(state, "decision")
    derived = replay(c, cp.plan(c), state.plans)
    assert len(derived) == len(decisions) + 1
    for r, d in zip(decisions, derived, strict=False):
        assert isinstance(d, Decision) and d.step.gait_id == r["gait_id"]
        assert d.state == r["state"]  # the hyperparameters, exactly
        assert (d.acquisition if r["acquisition"] is not None else None) == r["acquisition"]
    assert isinstance(derived[-1], Stop) and derived[-1].rule == plan_records(state, "stop")[-1]["rule"]


def test_adaptive_campaign_chooses_journals_and_stops_on_its_budget(tmp_path: Path) -> None:
    r = finbench("run", str(_campaign(tmp_path)), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "campaign complete: 10 done" in r.stdout
    out = tmp_path / "d"
    state = jn.read(out)
    decisions = plan_records(state, "decision")
    assert [d["order"] for d in decisions] == list(range(1, 11))
    assert len({d["gait_id"] for d in decisions}) == 10  # each gait measured once
    assert [d["phase"] for d in decisions] == ["seed"] * 4 + ["acquire"] * 6
    for d in decisions[4:]:  # the surrogate's reasons: acquisition value, predicted mean inside its interval
        assert d["acquisition"] > 0
        p = d["predicted"]
        assert p["thrust_n_lo90"] < p["thrust_n"] < p["thrust_n_hi90"]
        assert p["power_w_lo90"] < p["power_w"] < p["power_w_hi90"]
        assert d["estimate"]["loo_rmse_thrust_n"] > 0 and "theta" in d["state"]
    measured = plan_records(state, "measured")
    assert [m["gait_id"] for m in measured] == [d["gait_id"] for d in decisions]
    assert all(m["values"]["thrust_n_se"] > 0 and m["values"]["cycles_used"] == 5 for m in measured)
    stop = plan_records(state, "stop")
    assert len(stop) == 1 and stop[0]["rule"] == "budget_gaits"
    for e in state.gaits.values():  # the journal's gait entries are the chosen gaits, each done with its file
        assert e.state == "done" and sha256_of(out / e.file) == e.sha256
    assert sorted(state.gaits) == sorted(d["gait_id"] for d in decisions)
    # the seed design spans both directions (the candidates include backward twins)
    assert {d["gait"]["direction"] for d in decisions[:4]} == {"forward", "backward"}
    _check_replay(out)
    s = finbench("status", "d", cwd=tmp_path)
    assert s.returncode == 0, s.stderr
    assert "adaptive: measured 10/10" in s.stdout and "stopped by budget_gaits" in s.stdout
    assert "estimated model error" in s.stdout
    # the report marks the measured gaits and their order (analysis/report/adaptive.py, from the run's journal)
    for args in (("extract", "d", "-o", "ds"), ("report", "ds", "-o", "rep")):
        r = finbench(*args, cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "## Adaptive campaign: gaits measured and their order" in md
    assert "10 of 72 candidate gaits measured (budget 10); stopped by budget_gaits" in md
    assert f"| 1 | {decisions[0]['gait_id']} | seed |" in md
    assert (tmp_path / "rep" / "figures" / "adaptive_order_0.png").stat().st_size > 10_000


def test_target_error_ends_the_campaign_and_the_journal_says_so(tmp_path: Path) -> None:
    campaign = _campaign(tmp_path, budget=12, extra="target_thrust_n = 5.0\ntarget_power_w = 50.0")
    r = finbench("run", str(campaign), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    state = jn.read(tmp_path / "d")
    stop = plan_records(state, "stop")[-1]
    assert stop["rule"] == "target_error" and stop["measured"] == 4  # at the end of the seed design
    assert "leave-one-out" in stop["detail"]


def _kill_at_decision(proc: subprocess.Popen[str], out: Path, order: int, timeout: float = 180) -> None:
    """SIGKILL the run once the journal shows the gait of decision `order` running."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            state = jn.read(out)
        except (jn.JournalError, ValueError):
            state = None
        if state is not None:
            d = [r for r in plan_records(state, "decision") if r["order"] == order]
            entry = state.gaits.get(d[0]["gait_id"]) if d else None
            if entry is not None and entry.state in ("running", "done"):
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                return
        if proc.poll() is not None:
            pytest.fail(f"the run ended before decision {order}: {proc.stderr.read()}")  # type: ignore[union-attr]
        time.sleep(0.002)
    pytest.fail("timed out waiting for the run")


@pytest.mark.parametrize("kill_at", [7, 10])
def test_kill_9_then_resume_goes_on_with_the_same_gait_sequence(tmp_path: Path, kill_at: int) -> None:
    campaign = _campaign(tmp_path)
    r = finbench("run", str(campaign), "--out", "ref", "--yes", cwd=tmp_path)  # the uninterrupted run
    assert r.returncode == 0, r.stderr
    reference = _sequence(tmp_path / "ref")
    proc = subprocess.Popen([sys.executable, "-m", "bench", "run", str(campaign), "--out", "d", "--yes"],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    out = tmp_path / "d"
    _kill_at_decision(proc, out, kill_at)
    assert proc.returncode == -signal.SIGKILL
    before = _sequence(out)
    assert before == reference[:len(before)]  # the same seed, the same bench: the same choices up to the kill
    r = finbench("resume", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    after = _sequence(out)
    assert after[:len(before)] == before  # nothing decided is re-decided: the interrupted gait ran as chosen
    assert len(after) == 10 and len(set(after)) == 10
    state = jn.read(out)
    assert all(e.state == "done" for e in state.gaits.values()) and len(state.gaits) == 10
    _check_replay(out)  # every later decision is the planner's deterministic function of the measurements
    if kill_at == 10:  # killed in the last gait: every decision was made before the kill, from identical data
        assert after == reference


def test_a_campaign_halted_by_the_stop_guard_resumes_to_its_budget_with_failed_gaits_replaced(tmp_path: Path) -> None:
    """A corrupting link fails three gaits in a row and the stop guard halts; on a good link `resume` finishes the
    budget: failed gaits spend none of it (the planner excludes them and chooses others), the campaign ends complete
    (exit 0), and a second resume changes nothing. Before, the failed gaits used up the budget and every resume
    ended "re-runs them" with exit 1 without running anything."""
    campaign = _campaign(tmp_path, budget=6)
    r = finbench("run", str(campaign), "--out", "d", "--yes", "--device",
                 "sim://pdms-1-10?seed=2&speed=max&ber=0.00001", cwd=tmp_path)
    assert r.returncode == 2 and "halted by the stop guard" in r.stderr + r.stdout, r.stderr
    out = tmp_path / "d"
    failed = [e.gait_id for e in jn.read(out).gaits.values() if e.state == "failed"]
    assert len(failed) == 3
    r = finbench("resume", "d", "--yes", "--device", "sim://pdms-1-10?seed=2&speed=max", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "campaign complete (budget_gaits)" in r.stdout + r.stderr
    state = jn.read(out)
    ok = [m for m in plan_records(state, "measured") if "values" in m]
    assert len(ok) == 6 and len({m["gait_id"] for m in ok}) == 6
    assert not {m["gait_id"] for m in ok} & set(failed[:2])  # the two told as failed are never chosen again
    assert plan_records(state, "stop")[-1]["rule"] == "budget_gaits"
    _check_replay(out)  # with the failures in it, every decision is still the planner's function of the journal
    s = finbench("status", "d", cwd=tmp_path)
    assert s.returncode == 0 and "measured 6/6" in s.stdout and "campaign complete" in s.stdout, s.stdout
    again = finbench("resume", "d", "--yes", "--device", "sim://pdms-1-10?seed=2&speed=max", cwd=tmp_path)
    assert again.returncode == 0 and _sequence(out) == [d["gait_id"] for d in plan_records(state, "decision")]


@pytest.mark.parametrize("cut", ["decision", "entry", "done"])
def test_resume_from_each_crash_point_between_the_planner_records(tmp_path: Path, cut: str) -> None:
    """The journal cut where a kill -9 can leave it: after a decision (no gait entry yet), after its gait entry,
    after the gait is done (no `measured` record yet: resume measures the file). The resumed run keeps every
    decision made and derives the rest from the measurements."""
    r = finbench("run", str(_campaign(tmp_path, budget=8)), "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = tmp_path / "d"
    reference = _sequence(out)
    original = {m["order"]: m["values"] for m in plan_records(jn.read(out), "measured")}
    path = out / jn.JOURNAL_NAME
    lines = path.read_text().splitlines(keepends=True)
    import json

    records = [json.loads(line) for line in lines]
    at = next(i for i, x in enumerate(records) if x.get("event") == "decision" and x["order"] == 6)
    gait_id = records[at]["gait_id"]
    if cut != "decision":
        want = "pending" if cut == "entry" else "done"
        at = next(i for i in range(at, len(records)) if records[i].get("type") == "gait"
                  and records[i]["gait_id"] == gait_id and records[i]["state"] == want)
    path.write_text("".join(lines[:at + 1]))
    kept = jn.read(out)
    for f in out.glob("*.mcap"):  # recordings of gaits the cut journal does not know as done: never made
        if not any(e.file == f.name and e.state == "done" for e in kept.gaits.values()):
            f.unlink()
    r = finbench("resume", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    after = _sequence(out)
    assert after[:6] == reference[:6] and len(after) == 8 and len(set(after)) == 8
    state = jn.read(out)
    assert [m["order"] for m in plan_records(state, "measured")] == list(range(1, 9))
    if cut == "done":  # the finished gait's measurement, taken from its file on resume, is the one the run took
        assert plan_records(state, "measured")[5]["values"] == original[6]
    _check_replay(out)


def test_campaign_check_states_the_plan_and_bad_plan_keys_get_one_line(tmp_path: Path) -> None:
    r = finbench("campaign", "check", str(_campaign(tmp_path)), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "plan adaptive: up to 10 of the 72 candidate gaits" in r.stdout
    bad = _campaign(tmp_path, extra='strategy = "clever"', name="bad.toml")
    bad.write_text(bad.read_text().replace('strategy = "adaptive"\n', ""))
    r = finbench("campaign", "check", str(bad), cwd=tmp_path)
    assert r.returncode == 1 and "key 'plan.strategy'" in r.stderr and "table, adaptive, random" in r.stderr
    assert "Traceback" not in r.stderr
