"""Campaign journal: append-only, fsynced JSON lines in DIR/journal.jsonl; the reader tolerates a torn last line."""

from __future__ import annotations

import json
import os
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

JOURNAL_NAME = "journal.jsonl"
FORMAT_VERSION = 1
STATES = ("pending", "running", "done", "failed", "skipped")
FINAL_STATES = ("done", "skipped")  #: a resume never re-runs these


class JournalError(ValueError):
    """A journal cannot be read or does not match what is being resumed; the message says which and the fix."""


@dataclass
class GaitEntry:
    """The latest known state of one gait."""

    index: int
    gait_id: str
    state: str = "pending"
    file: str = ""
    sha256: str = ""
    attempts: int = 0
    reason: str = ""
    samples: int = 0
    samples_lost: int = 0
    time: str = ""

    def to_record(self) -> dict[str, Any]:
        return {"type": "gait", **self.__dict__}


@dataclass
class JournalState:
    """Everything the journal says: the campaign header, each gait's latest entry, and the session log."""

    header: dict[str, Any]
    gaits: dict[str, GaitEntry] = field(default_factory=dict)
    sessions: list[dict[str, Any]] = field(default_factory=list)
    torn_lines: int = 0
    plans: list[dict[str, Any]] = field(default_factory=list)  #: an adaptive campaign's planner records (bench.planner)

    def by_state(self) -> dict[str, list[GaitEntry]]:
        out: dict[str, list[GaitEntry]] = {s: [] for s in STATES}
        for entry in sorted(self.gaits.values(), key=lambda e: e.index):
            out[entry.state].append(entry)
        return out

    def remaining(self) -> list[GaitEntry]:
        """Gaits a resume must (re-)run, in campaign order: pending, running (interrupted) and failed."""
        return [e for e in sorted(self.gaits.values(), key=lambda e: e.index) if e.state not in FINAL_STATES]

    @property
    def complete(self) -> bool:
        return not self.remaining()


class Journal:
    """Appends records to DIR/journal.jsonl, one JSON object per line, fsynced before `append` returns."""

    def __init__(self, directory: str | Path) -> None:
        self.path = Path(directory) / JOURNAL_NAME
        self._fh: Any = None

    @classmethod
    def create(cls, directory: str | Path, header: dict[str, Any], entries: Iterable[GaitEntry]) -> Journal:
        """Start a new journal: the campaign header and every gait's initial entry. Refuses to replace one."""
        journal = cls(directory)
        if journal.path.exists():
            raise JournalError(f"{journal.path} exists: this directory holds a campaign; use `finbench resume "
                               f"{journal.path.parent}` or choose a new --out directory")
        journal.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = journal.path.with_name(f".{JOURNAL_NAME}.{os.getpid()}.tmp")  # unique per process
        lines = [{"type": "campaign", "format_version": FORMAT_VERSION, **header}]
        lines += [e.to_record() for e in entries]
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.writelines(json.dumps(r, sort_keys=True) + "\n" for r in lines)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, journal.path)  # the journal appears complete or not at all
        _fsync_dir(journal.path.parent)
        return journal

    def append(self, record: dict[str, Any]) -> None:
        """Write one record durably."""
        if self._fh is None:
            _drop_torn_tail(self.path)
            self._fh = open(self.path, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the session
        self._fh.write(json.dumps(record, sort_keys=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def update(self, entry: GaitEntry) -> None:
        """Record a gait's new state."""
        self.append(entry.to_record())

    def session(self, event: str, **fields: Any) -> None:
        """Record a session event (start, resume, stopped, fault, interrupted, finished)."""
        self.append({"type": "session", "event": event, **fields})

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


def read(directory: str | Path) -> JournalState:
    """Read DIR/journal.jsonl; a torn (partially written) last line is ignored and counted."""
    path = Path(directory) / JOURNAL_NAME
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise JournalError(f"{path}: no journal; is {directory} a campaign directory made by `finbench run`?") from None
    lines = raw.split(b"\n")
    state: JournalState | None = None
    torn = 0
    for number, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except ValueError:
            if number == len(lines) and not raw.endswith(b"\n"):  # only the unterminated last piece
                torn += 1  # the process died while writing the last line
                continue
            raise JournalError(f"{path}:{number}: corrupt journal line (not JSON); restore the file from a backup "
                               "or move the damaged line out") from None
        if not isinstance(record, dict):
            raise JournalError(f"{path}:{number}: journal line is not a JSON object; restore the file from a backup "
                               "or move the damaged line out")
        kind = record.get("type")
        if kind == "campaign":
            version = record.get("format_version", FORMAT_VERSION)
            if not isinstance(version, int) or isinstance(version, bool) or not 1 <= version <= FORMAT_VERSION:
                raise JournalError(f"{path}:{number}: journal format_version {version!r}; this finbench reads "
                                   f"versions 1-{FORMAT_VERSION}: update finbench, or restore the journal from a "
                                   "backup if it was edited")
            state = JournalState(header=record)
        elif state is None:
            raise JournalError(f"{path}:{number}: journal does not start with its campaign header")
        elif kind == "gait":
            fields = {k: v for k, v in record.items() if k != "type"}
            try:
                entry = GaitEntry(**fields)
            except TypeError:
                raise JournalError(f"{path}:{number}: gait line of the wrong shape (fields {sorted(fields)}); "
                                   "restore the file from a backup or move the damaged line out") from None
            if not isinstance(entry.gait_id, str) or entry.state not in STATES:
                raise JournalError(f"{path}:{number}: gait line with a bad gait_id or state {entry.state!r}; "
                                   "restore the file from a backup or move the damaged line out")
            state.gaits[entry.gait_id] = entry
        elif kind == "session":
            state.sessions.append(record)
        elif kind == "plan":
            problem = _plan_problem(record)
            if problem:
                raise JournalError(f"{path}:{number}: planner line {problem}; restore the file from a backup or move "
                                   "the damaged line out")
            state.plans.append(record)
    if state is None:
        kept = sorted(q.name for q in path.parent.glob("*.mcap"))
        if kept:  # never advise a fresh start over finished recordings without saying so
            raise JournalError(f"{path}: empty journal, beside {len(kept)} recording(s) ({kept[0]}, ...); restore the "
                               "journal from a backup, or move the recordings aside before starting the campaign "
                               "again into this directory")
        raise JournalError(f"{path}: empty journal; remove it and start the campaign again")
    state.torn_lines = torn
    return state


#: the fields each planner record needs (bench.planner writes them), and their JSON types
_PLAN_FIELDS: dict[str, dict[str, type | tuple[type, ...]]] = {
    "decision": {"order": int, "gait_id": str, "index": int, "state": dict},
    "measured": {"order": int, "gait_id": str, "index": int},
    "stop": {"rule": str},
}


def _plan_problem(record: dict[str, Any]) -> str:
    """What is wrong with a planner record ('' when nothing): an unknown event, or a field missing or of the wrong
    type (a measured record holds `values` or `failed`)."""
    event = record.get("event")
    need = _PLAN_FIELDS.get(event) if isinstance(event, str) else None
    if need is None:
        return f"with an unknown event {event!r}"
    for key, kind in need.items():
        value = record.get(key)
        if not isinstance(value, kind) or isinstance(value, bool):
            return f"({event}) without a valid {key!r}"
    if event == "measured" and not isinstance(record.get("values"), dict) and "failed" not in record:
        return "(measured) with neither 'values' nor 'failed'"
    return ""


def _drop_torn_tail(path: Path) -> None:
    """Cut a partial last line left by a killed writer, so the next record starts on its own line."""
    with open(path, "rb+") as fh:
        data = fh.read()
        if data and not data.endswith(b"\n"):
            fh.truncate(data.rfind(b"\n") + 1)
            fh.flush()
            os.fsync(fh.fileno())


def _fsync_dir(directory: Path) -> None:
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
