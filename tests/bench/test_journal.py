"""Campaign journal: durable appends, latest state per gait, torn last lines, refusal to replace a journal."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from bench import journal as jn


def _new(tmp_path: Path, n: int = 3) -> jn.Journal:
    entries = [jn.GaitEntry(i, f"g{i:04d}") for i in range(n)]
    return jn.Journal.create(tmp_path, {"campaign_id": "c1", "material": "rigid"}, entries)


def test_latest_record_per_gait_wins(tmp_path: Path) -> None:
    j = _new(tmp_path)
    j.update(jn.GaitEntry(0, "g0000", "running", attempts=1))
    j.update(jn.GaitEntry(0, "g0000", "done", file="g0000.mcap", sha256="ab", attempts=1))
    j.update(jn.GaitEntry(1, "g0001", "running", attempts=1))
    j.session("stopped", reason="test")
    j.close()
    state = jn.read(tmp_path)
    assert state.header["campaign_id"] == "c1" and state.header["format_version"] == jn.FORMAT_VERSION
    assert state.gaits["g0000"].state == "done" and state.gaits["g0000"].sha256 == "ab"
    assert [e.gait_id for e in state.remaining()] == ["g0001", "g0002"]
    assert state.by_state()["running"][0].gait_id == "g0001"
    assert state.sessions[-1]["event"] == "stopped"
    assert not state.complete


def test_torn_last_line_is_ignored_then_cut_before_the_next_append(tmp_path: Path) -> None:
    j = _new(tmp_path)
    j.update(jn.GaitEntry(0, "g0000", "done", attempts=1))
    j.close()
    with open(tmp_path / jn.JOURNAL_NAME, "a") as fh:
        fh.write('{"type": "gait", "gait_id": "g0001", "sta')
    state = jn.read(tmp_path)
    assert state.torn_lines == 1
    assert state.gaits["g0001"].state == "pending" and state.gaits["g0000"].state == "done"
    j2 = jn.Journal(tmp_path)
    j2.update(jn.GaitEntry(1, "g0001", "done", attempts=1))
    j2.close()
    lines = (tmp_path / jn.JOURNAL_NAME).read_text().splitlines()
    assert all(json.loads(line) for line in lines)  # every line whole again
    assert jn.read(tmp_path).gaits["g0001"].state == "done"


def test_a_corrupt_whole_line_before_a_torn_one_is_still_an_error(tmp_path: Path) -> None:
    _new(tmp_path).close()  # the line before the torn tail ends in a newline: it was written whole, so not torn
    path = tmp_path / jn.JOURNAL_NAME
    lines = path.read_text().splitlines()
    with open(path, "a") as fh:
        fh.write('{"garbage\n{"type": "gait", "sta')
    n = len(lines) + 1  # was ignored as torn: `finbench status` said "all gaits done" while resume refused
    with pytest.raises(jn.JournalError, match=rf"journal.jsonl:{n}: corrupt journal line"):
        jn.read(tmp_path)


def test_corrupt_middle_line_is_an_error_naming_the_line(tmp_path: Path) -> None:
    _new(tmp_path).close()
    path = tmp_path / jn.JOURNAL_NAME
    lines = path.read_text().splitlines()
    lines.insert(2, "garbage")
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(jn.JournalError, match=r"journal.jsonl:3: corrupt journal line"):
        jn.read(tmp_path)


def test_create_refuses_to_replace_an_existing_journal(tmp_path: Path) -> None:
    _new(tmp_path).close()
    before = (tmp_path / jn.JOURNAL_NAME).read_bytes()
    with pytest.raises(jn.JournalError, match="finbench resume"):
        _new(tmp_path, 5)
    assert (tmp_path / jn.JOURNAL_NAME).read_bytes() == before


def test_missing_journal_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(jn.JournalError, match="no journal"):
        jn.read(tmp_path)


def test_an_empty_journal_beside_recordings_never_advises_a_fresh_start_alone(tmp_path: Path) -> None:
    (tmp_path / jn.JOURNAL_NAME).write_text("")
    with pytest.raises(jn.JournalError, match="empty journal; remove it"):
        jn.read(tmp_path)
    (tmp_path / "g0000_x.mcap").write_bytes(b"finished")
    with pytest.raises(jn.JournalError, match=r"beside 1 recording\(s\) \(g0000_x.mcap, \.\.\.\); restore the journal"):
        jn.read(tmp_path)


def test_records_survive_a_kill_9_of_the_writer(tmp_path: Path) -> None:
    _new(tmp_path, 1000).close()
    code = (
        "import sys, os, signal\n"
        "from bench import journal as jn\n"
        "j = jn.Journal(sys.argv[1])\n"
        "for i in range(500):\n"
        "    j.update(jn.GaitEntry(i, f'g{i:04d}', 'done', attempts=1))\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    r = subprocess.run([sys.executable, "-c", code, str(tmp_path)], timeout=60)
    assert r.returncode == -9
    state = jn.read(tmp_path)
    assert len(state.by_state()["done"]) == 500


@pytest.mark.parametrize("version", [99, 0, "1", None, True])
def test_a_journal_of_another_format_version_is_refused_naming_it(tmp_path: Path, version: object) -> None:
    _new(tmp_path).close()
    path = tmp_path / jn.JOURNAL_NAME
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    header["format_version"] = version
    path.write_text("\n".join([json.dumps(header), *lines[1:]]) + "\n")
    with pytest.raises(jn.JournalError, match=r"journal.jsonl:1: journal format_version .*this finbench reads"):
        jn.read(tmp_path)


@pytest.mark.parametrize("record, problem", [
    ({"event": "decision", "order": 1, "gait_id": "g0000", "index": 0}, "without a valid 'state'"),
    ({"event": "decision", "order": "1", "gait_id": "g0000", "index": 0, "state": {}}, "without a valid 'order'"),
    ({"event": "measured", "order": 1, "gait_id": "g0000", "index": 0}, "neither 'values' nor 'failed'"),
    ({"event": "stop"}, "without a valid 'rule'"),
    ({"event": "guess"}, "unknown event"),
])
def test_a_damaged_planner_line_is_an_error_naming_the_line(tmp_path: Path, record: dict, problem: str) -> None:
    j = _new(tmp_path)
    j.append({"type": "plan", "event": "decision", "order": 1, "gait_id": "g0000", "index": 0, "state": {}})
    j.append({"type": "plan", **record})
    j.close()
    with pytest.raises(jn.JournalError, match=rf"journal.jsonl:6: planner line .*{problem}"):
        jn.read(tmp_path)
