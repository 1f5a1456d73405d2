"""Checks on a file a command is asked to write (--junit, view --save, merge -o, can-export -o/--dbc): nothing a
campaign or dataset holds, and no other kind of file, is overwritten; the folder must exist and be writable.

Each check raises OutputError with one line naming the path given and the fix, before anything is written.
"""

from __future__ import annotations

import os
from pathlib import Path

JOURNAL_NAME = "journal.jsonl"  #: marks a campaign directory (bench.journal.JOURNAL_NAME)
DATASET_META = "meta.json"  #: with *.parquet beside it, marks a dataset directory (analysis.dataset)
RRD_MAGIC = b"RRF"  #: Rerun's .rrd stream header ("RRF2" in rerun-sdk 0.2x-0.4x)


class OutputError(ValueError):
    """The output path is refused; the message names it and the fix."""


def data_directory(path: Path) -> tuple[str, Path] | None:
    """('campaign' | 'dataset', the directory) when PATH lies inside a campaign or dataset directory."""
    for d in Path(os.path.abspath(path)).parents:
        if (d / JOURNAL_NAME).is_file():
            return "campaign", d
        if (d / DATASET_META).is_file() and any(d.glob("*.parquet")):
            return "dataset", d
    return None


def _is_junit(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            head = fh.read(4096)
    except OSError:
        return False
    return b"<testsuites" in head and b'name="finbench"' in head


def _is_rrd(path: Path) -> bool:
    try:
        with open(path, "rb") as fh:
            return fh.read(len(RRD_MAGIC)) == RRD_MAGIC
    except OSError:
        return False


#: kind -> (suffix shown in messages, "an existing file of this kind may be replaced" test or None: never replaced)
KINDS = {"junit": ("JUnit XML", _is_junit), "rrd": (".rrd", _is_rrd), "mcap": (".mcap", None),
         "blf": ("CAN log", None), "dbc": ("DBC", None)}


KINDS_SUFFIX = {"junit": ".xml", "rrd": ".rrd", "mcap": ".mcap", "blf": ".blf", "dbc": ".dbc"}


def check_output(path: Path, kind: str, option: str, owned: tuple[Path, ...] = (),
                 campaign: Path | None = None) -> None:
    """Refuse PATH as the output of `option` (kind: a KINDS key) when it is empty, is inside a campaign or dataset
    directory (or inside `campaign`, the one being made; `owned` lists the command's own default outputs, which
    are allowed there), exists and is not a file of this kind (kinds without a test: exists at all), or its
    folder is missing or not writable."""
    what, same_kind = KINDS[kind]
    if str(path) in ("", ".") or path.name in ("", ".", ".."):
        given = "an empty path" if str(path) in ("", ".") else repr(str(path))
        raise OutputError(f"{option} needs a file name, not {given}; give e.g. {option} "
                          f"out{KINDS_SUFFIX.get(kind, '')}")
    mine = any(os.path.abspath(path) == os.path.abspath(o) for o in owned)
    if not mine:
        inside = data_directory(path)
        if inside is None and campaign is not None:
            c = Path(os.path.abspath(campaign))
            if c in Path(os.path.abspath(path)).parents:
                inside = ("campaign", c)
        if inside is not None:
            raise OutputError(f"{path} is inside the {inside[0]} directory {inside[1]}: {option} writes nothing "
                              f"there (nothing was written); give a path outside it")
    if path.is_dir() or (path.exists() and not path.is_file()):
        raise OutputError(f"{path} exists and is not a file; give another {option} (nothing was written)")
    if path.exists() and (same_kind is None or not same_kind(path)):
        kind_note = "" if same_kind is None else f" that is not a {what} file finbench wrote"
        raise OutputError(f"{path} exists{kind_note}; give another {option} or delete it first (nothing was "
                          "overwritten)")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        why = "is not a folder" if parent.exists() else "does not exist"
        raise OutputError(f"cannot write {path}: the folder {parent} {why}; create it or give another {option} "
                          "(nothing was written)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"cannot write {path}: {parent} is not writable; give {option} a path in a writable "
                          "folder")
