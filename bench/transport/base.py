"""The byte-link interface every device URL opens, and the one error type transports raise."""

from __future__ import annotations

from typing import Protocol


class TransportError(RuntimeError):
    """A device URL could not be opened; the message is one line naming the problem and the fix."""


class Link(Protocol):
    """A byte link to a device, pyserial-style: read(size) waits at most `timeout` seconds for the first byte."""

    url: str
    timeout: float | None

    @property
    def in_waiting(self) -> int: ...
    def read(self, size: int = 1) -> bytes: ...
    def write(self, data: bytes) -> int | None: ...
    def close(self) -> None: ...
