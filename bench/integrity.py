"""A campaign directory's files against its journal: each done gait's recording must match the sha256 journaled when
it was finished (docs/reliability.md, "Integrity"). extract, status, replay and view check a recording this way
before they read it, and `finbench verify` checks a whole directory."""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from bench import journal as jn
from domain.checksum import changed
from domain.recording.reader import RecordingError

FIX = "the finished file was altered or damaged: restore it from a backup of the campaign directory"


@lru_cache(maxsize=64)
def _journaled(directory: Path, mtime_ns: int, size: int) -> dict[str, str]:
    """file name -> sha256 of every done gait in DIR's journal (cached per journal version: mtime and size)."""
    state = jn.read(directory)
    return {e.file: e.sha256 for e in state.gaits.values() if e.state == "done" and e.file}


def journaled_sha256(path: str | Path) -> str | None:
    """The sha256 the campaign journal beside `path` recorded for it, or None (no journal there, or the journal
    does not list this file as done). A journal that cannot be read is a RecordingError naming it."""
    path = Path(path)
    journal = path.parent / jn.JOURNAL_NAME
    try:
        st = journal.stat()
    except OSError:
        return None
    try:
        return _journaled(path.parent.resolve(), st.st_mtime_ns, st.st_size).get(path.name)
    except jn.JournalError as exc:
        raise RecordingError(str(exc)) from None


def check_recording(path: str | Path) -> None:
    """Raise RecordingError (one line naming the file) when `path` is a done gait of a campaign directory and differs
    from the sha256 its journal recorded; a recording outside a campaign directory passes (its CRCs are checked by
    the reader)."""
    expected = journaled_sha256(path)
    if expected is None:
        return
    problem = changed(path, expected)
    if problem is not None:
        raise RecordingError(f"{path}: {problem} against the campaign journal; {FIX}")


def _done_problems(directory: Path) -> list[tuple[Path, str, str]]:
    """(path, problem, gait_id) per done gait whose file is missing or differs from the journal's sha256."""
    state = jn.read(directory)
    problems = []
    for entry in sorted(state.gaits.values(), key=lambda e: e.index):
        if entry.state != "done":
            continue
        path = directory / (entry.file or f"{entry.gait_id}.mcap")
        problem = changed(path, entry.sha256)
        if problem is not None:
            problems.append((path, problem, entry.gait_id))
    return problems


def campaign_problems(directory: str | Path) -> list[str]:
    """One line per done gait whose file is missing or differs from the journal's sha256; [] when intact."""
    return [f"{path}: {problem} against the campaign journal ({gait_id} is journaled done)"
            for path, problem, gait_id in _done_problems(Path(directory))]


def missing_recordings(directory: str | Path) -> list[Path]:
    """The recordings of done gaits that are missing from DIR (journaled done, no file); [] when none. Gaits not done
    (failed, skipped, pending) have no file to miss. A journal that cannot be read is a JournalError."""
    return [path for path, problem, _ in _done_problems(Path(directory)) if problem == "missing"]
