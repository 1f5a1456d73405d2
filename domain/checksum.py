"""The one checksum helper: SHA-256 of a file or of a JSON document's content, and the check of a file against the
checksum recorded for it.

Recordings (the campaign journal), dataset tables (meta.json) and model weights (the card) all record a SHA-256 when
written; every reader checks it with `verify_file` before use, so a changed byte on disk is a one-line error naming
the file instead of a silently different value. A model card records `json_sha256` of its own content
(docs/reliability.md, "Integrity").
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path


class IntegrityError(ValueError):
    """A file differs from the checksum recorded for it (or is missing); one line naming the file and the fix."""


def sha256_of(path: str | Path) -> str:
    """Hex SHA-256 of a file."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def json_sha256(value: object) -> str:
    """Hex SHA-256 of a JSON value's canonical text (sorted keys, no spaces, ASCII escapes). Computed on the parsed
    form, so a value and its written-then-parsed copy have the same digest whatever the file's indentation, key order
    or number spelling (`1e-05` and `0.00001`); floats round-trip exactly through Python's `json`."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def changed(path: str | Path, expected: str | None) -> str | None:
    """What is wrong with `path` against its recorded `expected` SHA-256 ("missing", "changed", "no checksum
    recorded"), or None when it matches."""
    path = Path(path)
    if not isinstance(expected, str) or len(expected) != 64:
        return "no checksum recorded"
    if not path.is_file():
        return "missing"
    try:
        digest = sha256_of(path)
    except OSError as exc:
        return f"unreadable ({exc.strerror})"
    return None if digest == expected else f"changed (sha256 {digest[:12]}, recorded {expected[:12]})"


def verify_file(path: str | Path, expected: str | None, recorded_in: str, fix: str) -> None:
    """Raise IntegrityError (one line: the file, what is wrong, where the checksum is kept, the fix) unless `path`
    matches its recorded SHA-256."""
    problem = changed(path, expected)
    if problem is not None:
        raise IntegrityError(f"{path}: {problem} against {recorded_in}; {fix}")
