"""One writer per campaign directory: an OS lock on DIR/.finbench.lock held by `run` and `resume` (docs/reliability.md).

The lock is `fcntl.flock` (the standard library; `filelock`, torch's dependency, uses the same call on POSIX but keeps
no holder record, and finbench's bench runs on POSIX hosts: pseudo-terminals, serial ports). The kernel drops the
lock when its process dies however it dies, so a lock file left by a dead PID is simply taken over (a stale lock
recovers by itself). The file holds the holder's PID, host and command, so a refused second writer is told who
holds it. The lock file is removed on release; an inode check after locking makes a writer that locked a file
just removed by the previous holder try again.
"""

from __future__ import annotations

import datetime as dt
import fcntl
import json
import os
import socket
import sys
from pathlib import Path
from typing import Any

LOCK_NAME = ".finbench.lock"


class LockError(RuntimeError):
    """The directory is held by another writer (or cannot be locked); one line naming the holder and the fix."""


def holder(directory: str | Path) -> dict[str, Any]:
    """What the lock file says about its holder ({} when there is none or it cannot be read)."""
    try:
        data = json.loads((Path(directory) / LOCK_NAME).read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def pid_alive(pid: int) -> bool:
    """Whether a process with this PID exists on this host."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class CampaignLock:
    """The exclusive lock of one campaign directory; `acquire` makes the directory if needed."""

    def __init__(self, directory: str | Path, command: str) -> None:
        self.directory = Path(directory)
        self.path = self.directory / LOCK_NAME
        self.command = command
        self._fd: int | None = None
        self.recovered: dict[str, Any] = {}  #: the holder record of a dead process's lock that was taken over

    def acquire(self) -> CampaignLock:
        """Take the lock without waiting; LockError naming the holder (PID, host, command) when another has it."""
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise LockError(f"{self.directory}: cannot create the campaign directory ({exc.strerror}); choose a "
                            "writable --out directory") from None
        for _ in range(20):
            try:
                fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            except OSError as exc:
                raise LockError(f"{self.directory}: cannot write in the campaign directory ({exc.strerror}); "
                                "fix its permissions or copy it somewhere writable") from None
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                raise LockError(self._held_line()) from None
            try:
                same = os.fstat(fd).st_ino == os.stat(self.path).st_ino
            except FileNotFoundError:
                same = False
            if same:
                self._fd = fd
                self._write_record(fd)
                return self
            os.close(fd)  # the previous holder removed the file between our open and lock: lock the new one
        raise LockError(f"{self.path}: could not lock (the file keeps being replaced); try again")

    def _held_line(self) -> str:
        h = holder(self.directory)
        who = (f"PID {h.get('pid', '?')} on {h.get('host', '?')} (`{h.get('command', 'finbench')}` since "
               f"{h.get('since', '?')})") if h else "another process"
        return (f"{self.directory}: another finbench is writing this campaign: {who}; wait for it to finish, or "
                "stop it (Ctrl-C) and then `finbench resume`")

    def _write_record(self, fd: int) -> None:
        old = holder(self.directory)
        if old.get("pid") and old.get("host") == socket.gethostname() and not pid_alive(int(old["pid"])):
            self.recovered = old  # a stale lock file from a dead process: the kernel released its lock
        record = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.command,
                  "since": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"), "argv": sys.argv[:6]}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)

    def release(self, remove_empty_dir: bool = False) -> None:
        """Drop the lock and its file; with `remove_empty_dir`, also the directory if nothing else is in it (a run
        refused before it wrote anything leaves nothing to delete)."""
        if self._fd is None:
            return
        try:
            self.path.unlink(missing_ok=True)
        finally:
            os.close(self._fd)  # closing the descriptor releases the flock
            self._fd = None
        if remove_empty_dir:
            try:
                self.directory.rmdir()
            except OSError:
                pass  # not empty (or already gone)

    def __enter__(self) -> CampaignLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
