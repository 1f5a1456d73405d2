"""Campaigns under each fault class (sim:// URL options): data intact, faults counted, journal resumable."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from helpers import check_recording, done_checksums, finbench, samples_by_index, write_campaign

from analysis.dataset import extract_all, find_recordings
from bench import journal as jn
from domain.recording.reader import read_recording

pytestmark = pytest.mark.usefixtures("fin_sim")
BASE = "sim://rigid?seed=7&speed=max"
MAX_LOSS = 0.05
#: fault class -> URL options (grace_ms: a lost SAMPLES block costs fin-sim one lockstep credit; it waits that long)
CLASSES = {
    "bit errors": "ber=2e-6&grace_ms=200",
    "dropped bytes": "drop=2e-5&grace_ms=200",
    "duplicated bytes": "dup=2e-5&grace_ms=200",
    "mixed (ber+drop+dup, tx and rx)": "ber=1e-6&drop=1e-5&dup=1e-5&grace_ms=200",
    "stalls": "stall_every=150&stall_ms=150",
    "disconnect + reconnect": "disconnect_every=700&reopen_fail=1",
    "device reset mid-gait": "reset_every=900",
    "drops at the default threshold 0.001": "drop=3e-6&grace_ms=200",
}
#: classes run at the default threshold 0.001 (gaits over it are retried, then failed)
STRICT = {"drops at the default threshold 0.001"}


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The fault-free campaign of the same seed."""
    tmp = tmp_path_factory.mktemp("clean")
    r = finbench("run", str(write_campaign(tmp / "c.toml", BASE)), "--out", "d", "--yes", cwd=tmp)
    assert r.returncode == 0, r.stderr
    return tmp / "d"


def _truth_agrees(out: Path) -> None:
    rows, report = extract_all(find_recordings([out]), workers=1)
    assert rows and not report.skipped
    for row in rows:
        g = row.gait
        se = g["thrust_std_n"] / np.sqrt(g["cycles_used"]) + 0.005
        assert abs(g["thrust_n"] - g["truth_thrust_n"]) < 4 * se, g["gait_id"]


@pytest.mark.parametrize("fault", list(CLASSES))
def test_campaign_under_fault(tmp_path: Path, fault: str, clean_run: Path, figures: dict[str, Any]) -> None:
    options = CLASSES[fault]
    url = f"{BASE}&{options}"
    max_loss = 0.001 if fault in STRICT else MAX_LOSS
    campaign = write_campaign(tmp_path / "c.toml", BASE, max_loss=max_loss)
    r = finbench("run", str(campaign), "--out", "d", "--device", url, "--yes", cwd=tmp_path)
    out = tmp_path / "d"
    state = jn.read(out)
    by = state.by_state()
    if r.returncode != 0:  # stopped: the journal must be resumable, and resume must finish the rest
        assert r.returncode in (1, 2, 3), r.stderr  # 1: ran to the end with failed gaits
        r2 = finbench("resume", "d", "--yes", cwd=tmp_path)
        assert r2.returncode in (0, 1, 2), r2.stderr
        state = jn.read(out)
        by = state.by_state()
    assert not by["pending"] and not by["running"], by
    done_checksums(out)
    link_errors, data_lost, missing = 0, 0, 0
    clean_state = jn.read(clean_run)
    for e in state.gaits.values():
        if e.state != "done":
            continue
        counts = check_recording(out / e.file, max_loss)  # asserts every missing sample is counted
        missing += counts["samples_lost"]
        link_errors += counts["crc"] + counts["framing"] + counts["length"] + counts["sequence_gap"]
        if fault == "stalls":  # nothing is lost, only late: every sample equals the fault-free run's
            mine = samples_by_index(out / e.file)
            clean = samples_by_index(clean_run / clean_state.gaits[e.gait_id].file)
            data_lost += sum(1 for i, row in mine.items() if clean.get(i) != row)
            assert mine == clean, e.gait_id
    for evidence in sorted((out / "failed").glob("*.mcap")):  # failed attempts count their link errors too
        link = read_recording(evidence, validate=True).messages["/fin/link"][-1]
        link_errors += link.crc + link.framing + link.length + link.sequence_gap
    if "ber" in options or "drop" in options or "dup" in options:
        assert link_errors > 0, "byte faults were injected but no recording counted a link error"
    if "disconnect" in options or "reset" in options:
        assert any(e.attempts > 1 for e in state.gaits.values()), "no gait was re-run after a lost link"
    if by["done"]:
        _truth_agrees(out)
    failed = by["failed"]
    figures["faults"].append({
        "fault": fault, "options": options, "gaits": len(state.gaits),
        "retried": sum(1 for e in state.gaits.values() if e.attempts > 1),
        "attempts": sum(e.attempts for e in state.gaits.values()), "link_errors": link_errors,
        "missing": missing, "data_lost": data_lost,
        "outcome": "finished" if not failed else f"{len(failed)} failed (kept as evidence)",
    })
