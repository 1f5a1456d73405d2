"""`finbench sim`'s server: the simulated bench on one pseudo-terminal that outlives its clients.

fin-sim itself serves one host session and exits when that host closes the port (firmware/port/host). The server
keeps its own pty (the port printed, valid until Ctrl-C) and forwards bytes between it and a fin-sim child. When a
client closes the port, the child is stopped and a new one started, so every client session starts from a fresh
device state (IDLE, nothing latched, simulated time from 0), as a controller does after a power cycle.

How a client's coming and going is seen: a HELLO after the session's first one begins a new session (a client
that closed and reopened the port faster than the hangup could be seen, or one that reconnects). And until a client
writes, the server holds the pty's slave side open itself (so no hangup is reported before anyone connected); at its
first bytes the server lets go, so the client's close shows as a hangup on the master side. Then the server takes
the slave again and flushes what the old client left unread, so the next client never reads the previous session's
frames.
"""

from __future__ import annotations

import errno
import os
import select
import termios
import tty
from collections.abc import Callable

from bench.transport.sim import SimProcess
from protocol.framing import FrameDecoder
from protocol.messages import Hello

CHUNK = 1 << 16
MAX_PENDING = 1 << 20  #: bytes queued towards one side before the other side is no longer read (backpressure)


class SimServer:
    """fin-sim for `material` behind a stable pty (`port`); `serve()` until `until()` is true."""

    def __init__(self, material: str, options: dict[str, str] | None = None,
                 on_event: Callable[[str], None] = lambda line: None) -> None:
        self.material, self.options, self.on_event = material, dict(options or {}), on_event
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self.sessions = 0  #: client sessions served (begun)
        self.connected = False
        self.sim: SimProcess | None = None
        self._sim_fd: int | None = None
        self._to_sim = bytearray()
        self._to_client = bytearray()
        self._hello = False  #: the current session has said HELLO
        self._frames = FrameDecoder()  #: the client's bytes, scanned for HELLO
        self._start_sim()

    # ---------------------------------------------------------------- the fin-sim child

    def _start_sim(self) -> None:
        self._hello = False
        self._frames = FrameDecoder()
        self.sim = SimProcess(self.material, self.options)
        fd = os.open(self.sim.port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        tty.setraw(fd)
        self._sim_fd = fd

    def _stop_sim(self) -> None:
        if self._sim_fd is not None:
            try:
                os.close(self._sim_fd)  # fin-sim sees its host go away and exits
            except OSError:
                pass
            self._sim_fd = None
        if self.sim is not None:
            self.sim.stop()
            self.sim = None
        self._to_sim.clear()

    # ---------------------------------------------------------------- sessions

    def _client_arrived(self) -> None:
        self.connected = True
        self.sessions += 1
        if self._slave is not None:  # from now on the client's close shows up as a hangup
            os.close(self._slave)
            self._slave = None
        self.on_event(f"session {self.sessions}: a client connected")

    def _client_left(self) -> None:
        """The client closed the port: a fresh fin-sim for the next one, and nothing of this session left over."""
        self.connected = False
        self._to_client.clear()
        self._stop_sim()
        self._slave = os.open(self.port, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self._slave)
        # the frames the old client never read (only those: a next client may already have written its HELLO)
        termios.tcflush(self._slave, termios.TCIFLUSH)
        self._start_sim()
        self.on_event(f"session {self.sessions} ended; the next client gets a fresh device")

    # ---------------------------------------------------------------- forwarding

    def serve(self, until: Callable[[], bool] = lambda: False, poll_s: float = 0.2) -> None:
        """Forward bytes both ways until `until()` (checked at least every `poll_s`)."""
        while not until():
            self.step(poll_s)

    def step(self, timeout_s: float) -> None:
        """One poll: read what is ready, write what is queued, notice a client that left or a child that died."""
        poller = select.poll()
        want_master = select.POLLIN | (select.POLLOUT if self._to_client else 0)
        if len(self._to_sim) >= MAX_PENDING:
            want_master &= ~select.POLLIN
        poller.register(self.master, want_master)
        if self._sim_fd is not None:
            want_sim = (select.POLLIN if len(self._to_client) < MAX_PENDING else 0) | \
                (select.POLLOUT if self._to_sim else 0)
            poller.register(self._sim_fd, want_sim)
        for fd, events in poller.poll(timeout_s * 1000):
            if fd == self.master:
                self._master_ready(events)
            elif fd == self._sim_fd:
                self._sim_ready(events)

    def _master_ready(self, events: int) -> None:
        if events & select.POLLIN or events & (select.POLLHUP | select.POLLERR):
            try:
                data = os.read(self.master, CHUNK)
            except BlockingIOError:
                data = None
            except OSError as exc:  # EIO: no one holds the slave side any more
                if exc.errno == errno.EIO and self.connected:
                    self._client_left()
                return
            if data:
                if not self.connected:
                    self._client_arrived()
                self._client_bytes(data)
            elif data == b"" and self.connected:
                self._client_left()
                return
        if events & select.POLLOUT and self._to_client:
            self._to_client = self._write(self.master, self._to_client)

    def _client_bytes(self, data: bytes) -> None:
        """Queue the client's bytes for fin-sim; a second HELLO starts a new session on a fresh fin-sim (the chunk
        that holds it goes to the new one: a session's first write is its HELLO)."""
        hellos = sum(f.type == Hello.TYPE for f in self._frames.feed(data))
        if hellos and self._hello:
            self.on_event(f"session {self.sessions} ended (a new HELLO); the next gets a fresh device")
            self._to_client.clear()
            self._stop_sim()
            self._start_sim()
            self.sessions += 1
            self.on_event(f"session {self.sessions}: a client connected")
            self._frames.feed(data)
        self._hello = self._hello or bool(hellos)
        self._to_sim += data

    def _sim_ready(self, events: int) -> None:
        assert self._sim_fd is not None
        if events & (select.POLLIN | select.POLLHUP | select.POLLERR):
            try:
                data = os.read(self._sim_fd, CHUNK)
            except BlockingIOError:
                data = None
            except OSError:
                data = b""
            if data == b"":  # fin-sim went away by itself (a crash): a fresh one, as after a reset
                self.on_event("fin-sim exited; starting a fresh one (the client sees a device reset)")
                self._stop_sim()
                self._start_sim()
                return
            if data and self.connected:
                self._to_client += data
        if events & select.POLLOUT and self._to_sim and self._sim_fd is not None:
            self._to_sim = self._write(self._sim_fd, self._to_sim)

    @staticmethod
    def _write(fd: int, pending: bytearray) -> bytearray:
        try:
            n = os.write(fd, pending)
        except BlockingIOError:
            return pending
        except OSError:
            return bytearray()
        return pending[n:]

    def close(self) -> None:
        self._stop_sim()
        for fd in (self.master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
