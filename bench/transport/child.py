"""A host-build executable (fin-sim, fin-bus) run as a child process that prints `PORT <pty path>` when ready."""

from __future__ import annotations

import select
import subprocess

from bench.transport.base import TransportError


def stop_process(process: subprocess.Popen, timeout_s: float = 5.0) -> None:  # type: ignore[type-arg]
    """Terminate a child process, kill it if it has not exited within `timeout_s`, and reap it."""
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class PortProcess:
    """Starts `args`, waits up to 10 s for its `PORT /dev/pts/N` line, and stops it (terminate, then kill)."""

    def __init__(self, args: list[str], name: str) -> None:
        self.name = name
        # stdin is a pipe we never write: when this process ends, however it ends, the child sees it close (fin-sim
        # then exits even before the host's first byte: firmware/port/host/host_link.c), so no orphan is left
        self.process = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        text=True)
        self.port = self._read_port_line()

    def _read_port_line(self) -> str:
        assert self.process.stdout is not None
        ready, _, _ = select.select([self.process.stdout], [], [], 10.0)
        line = self.process.stdout.readline() if ready else ""
        if not line.startswith("PORT "):
            err = self._stop_reading_stderr()
            raise TransportError(f"{self.name} did not start: {err or line.strip() or 'no PORT line within 10 s'}")
        return line.split(None, 1)[1].strip()

    def _stop_reading_stderr(self) -> str:
        """Stop a child that failed to start and return its own error message as one line (its stderr is read
        before the pipes close: the message names what it refused, e.g. a bad URL option)."""
        if self.process.poll() is None:
            self.process.terminate()
        try:
            _, err = self.process.communicate(timeout=5)
        except subprocess.TimeoutExpired:
            self.process.kill()
            _, err = self.process.communicate()
        lines = [x.strip() for x in (err or "").splitlines() if x.strip()]
        return "; ".join(lines)[:300]

    def stop(self) -> None:
        """Terminates the process (kills it if it does not exit within 5 s) and closes its pipes."""
        stop_process(self.process)
        for stream in (self.process.stdin, self.process.stdout, self.process.stderr):
            if stream:
                stream.close()
