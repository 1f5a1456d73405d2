"""Logging for the finbench command line: stdlib `logging` under the logger "finbench".

- `finbench -v ...` shows INFO on the terminal (`-vv` DEBUG); without it only warnings and errors appear there.
- `finbench --log-file PATH ...` appends every record (DEBUG and up) to PATH.
- `run` and `resume` also append to the campaign's own log, DIR/finbench.log (INFO and up: what the technician saw,
  the session events, the outcome), so a day's warnings are kept beside the journal.
- On a terminal, warnings are yellow and errors red (click.style), unless NO_COLOR is set (https://no-color.org).

Lines a command has already shown on the terminal itself (the run's progress bar writes its warnings through tqdm)
are logged with `extra=SHOWN`: the files get them, the terminal handler does not print them twice.
"""

from __future__ import annotations

import logging
import logging.handlers
import os
import re
import sys
from pathlib import Path
from typing import IO, Any

import click

LOGGER = "finbench"
LOG_NAME = "finbench.log"  #: the campaign directory's own log
SHOWN = {"shown": True}  #: `extra` for a record already written to the terminal
FORMAT = "%(asctime)s %(levelname)-7s %(name)s: %(message)s"

log = logging.getLogger(LOGGER)
log.addHandler(logging.NullHandler())  # a library until the CLI configures it: no "last resort" printing


def get(name: str = "") -> logging.Logger:
    """The finbench logger, or a child of it (`get("runner")` -> finbench.runner)."""
    return log.getChild(name) if name else log


def use_colour(stream: IO[str] | Any) -> bool:
    """Colour only on a terminal, and never when NO_COLOR is set (to anything)."""
    if "NO_COLOR" in os.environ:
        return False
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except (OSError, ValueError):
        return False


def styled(line: str, level: int, stream: IO[str] | Any) -> str:
    """`line` coloured for its level when `stream` is a colour terminal: warnings yellow, errors red."""
    if level < logging.WARNING or not use_colour(stream):
        return line
    if level >= logging.ERROR:
        return click.style(line, fg="red", bold=True)
    return click.style(line, fg="yellow")


class TerminalHandler(logging.Handler):
    """Writes records to stderr as `warning: ...` / `error: ...` lines (plain `...` for INFO), coloured on a
    terminal; through tqdm.write, so a progress bar on the same terminal is not torn."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        super().__init__()
        self.stream = stream

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "shown", False):
            return
        stream = self.stream or sys.stderr
        try:
            msg = record.getMessage()
            prefix = {logging.WARNING: "warning: ", logging.ERROR: "error: ", logging.CRITICAL: "error: "}
            line = styled(prefix.get(record.levelno, "") + msg, record.levelno, stream)
            from tqdm import tqdm

            tqdm.write(line, file=stream)
        except Exception:  # noqa: BLE001 - logging must never raise into the caller
            self.handleError(record)


def configure(verbose: int = 0, log_file: Path | None = None, stream: IO[str] | None = None) -> None:
    """Set up the terminal handler (WARNING, INFO with -v, DEBUG with -vv) and the --log-file handler."""
    for h in list(log.handlers):
        if isinstance(h, TerminalHandler) or getattr(h, "finbench_cli", False):
            log.removeHandler(h)
            h.close()
    terminal = TerminalHandler(stream)
    terminal.setLevel(logging.DEBUG if verbose >= 2 else logging.INFO if verbose == 1 else logging.WARNING)
    log.addHandler(terminal)
    log.setLevel(logging.DEBUG)
    if log_file is not None:
        handler = file_handler(log_file, logging.DEBUG)
        handler.finbench_cli = True  # type: ignore[attr-defined]
        log.addHandler(handler)


_RECORD = re.compile(rb"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d,\d{3} (DEBUG|INFO|WARNING|ERROR|CRITICAL) ")


def appendable_log(path: Path) -> bool:
    """Whether --log-file may append to `path`: missing, empty, or a log finbench wrote (its first line a record in
    FORMAT); never another file (a campaign TOML given by mistake would get log lines mixed into it)."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(200)
    except FileNotFoundError:
        return True
    except OSError:
        return True  # unreadable: the handler's own error says why
    return not head or _RECORD.match(head) is not None


def file_handler(path: Path, level: int = logging.INFO) -> logging.FileHandler:
    """An appending UTF-8 file handler with timestamps (the folder is created)."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    handler = logging.FileHandler(path, encoding="utf-8")
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter(FORMAT))
    return handler


class CampaignLog:
    """DIR/finbench.log while a run or resume is going. Entered before the directory is known (or may be written):
    records are buffered; `open(DIR)` writes them to the file and appends from then on; on exit the handlers are
    detached and closed (a run refused before `open` leaves no log file)."""

    def __init__(self) -> None:
        self.path: Path | None = None
        self.handler: logging.FileHandler | None = None
        self.buffer = logging.handlers.MemoryHandler(capacity=100_000, flushLevel=logging.CRITICAL + 1)
        self.buffer.setLevel(logging.INFO)

    def __enter__(self) -> CampaignLog:
        log.addHandler(self.buffer)
        if log.level == logging.NOTSET or log.level > logging.INFO:
            log.setLevel(logging.INFO)
        return self

    def open(self, directory: Path) -> None:
        """Start writing DIR/finbench.log: what was buffered first."""
        self.path = Path(directory) / LOG_NAME
        self.handler = file_handler(self.path, logging.INFO)
        self.buffer.setTarget(self.handler)
        self.buffer.flush()
        log.removeHandler(self.buffer)
        log.addHandler(self.handler)

    def __exit__(self, *exc: object) -> None:
        log.removeHandler(self.buffer)
        self.buffer.setTarget(None)  # type: ignore[arg-type]
        self.buffer.buffer.clear()
        self.buffer.close()
        if self.handler is not None:
            log.removeHandler(self.handler)
            self.handler.close()
            self.handler = None
