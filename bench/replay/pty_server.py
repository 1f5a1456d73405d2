"""Serves a ReplayMock on a pseudo-terminal (for external tools): host bytes in, due chunks out on deadlines.

A refused command is answered NACK OUT_OF_RANGE and its one-line reason goes to `on_refused` (stderr for the CLI);
a HELLO after the session started begins the recording again from its first gait (a new session).
"""

from __future__ import annotations

import os
import select
import time
import tty
from collections.abc import Callable

from bench.replay.mock import ReplayMock, ReplayRefused
from bench.replay.script import Script
from protocol.messages import Hello


class PtyServer:
    """A pseudo-terminal whose far end behaves like the device that made the recording."""

    def __init__(self, script: Script, speed: float | None, on_refused: Callable[[str], None] = print,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.script, self.speed, self.on_refused, self.clock = script, speed, on_refused, clock
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # kept open: the port stays valid while tools come and go
        self.port = os.ttyname(self._slave)
        self.mock = ReplayMock(script, speed)
        self.sessions = 1

    def serve(self, until: Callable[[], bool] = lambda: False) -> None:
        """Runs until `until()` is true (checked at least every 50 ms)."""
        while not until():
            self.step(0.05)

    def step(self, max_wait: float) -> None:
        """Sends what is due, then waits for host bytes until the next deadline (at most max_wait seconds)."""
        now = self.clock()
        while True:
            data, wake = self.mock.poll(now)
            if not data:
                break
            os.write(self.master, data)
            now = self.clock()
        wait = max_wait if wake is None else max(0.0, min(max_wait, wake - now))
        ready, _, _ = select.select([self.master], [], [], wait)
        if ready:
            self._host(os.read(self.master, 65536))

    def _host(self, data: bytes) -> None:
        if self.mock.phase != "connect" and Hello.TYPE in data and self._is_hello(data):
            self.mock = ReplayMock(self.script, self.speed)
            self.sessions += 1
        try:
            self.mock.host_bytes(data, self.clock())
        except ReplayRefused as exc:
            self.on_refused(str(exc))
            if exc.frame is not None:
                self.mock.nack(exc.frame)

    @staticmethod
    def _is_hello(data: bytes) -> bool:
        from protocol.framing import FrameDecoder

        return any(f.type == Hello.TYPE for f in FrameDecoder().feed(data))

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
