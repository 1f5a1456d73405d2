"""The byte-link interface every device URL opens, with its capabilities and their defaults, and the one error
type transports raise."""

from __future__ import annotations

import subprocess
from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from bench.transport.can_bus import CanBusMux


class TransportError(RuntimeError):
    """A device URL could not be opened; the message is one line naming the problem and the fix."""


class Link(ABC):
    """A byte link to a device, pyserial-style: read(size) waits at most `timeout` seconds for the first byte.

    Capabilities are properties with defaults (as python-can's BusABC declares a bus's), overridden by the
    transports that have them; users read them from any link, never probe with getattr.
    """

    url: str
    timeout: float | None

    @property
    def lockstep(self) -> bool:
        """The device paces its output by the host's heartbeats (fin-sim, fin-bus nodes): no wall-clock keep-alive."""
        return False

    @property
    def process(self) -> subprocess.Popen | None:
        """The child process serving the link (fin-sim), if any."""
        return None

    @property
    def mux(self) -> CanBusMux | None:
        """The shared CAN bus the link is a node on (its raw frames can be captured), if any."""
        return None

    @property
    @abstractmethod
    def in_waiting(self) -> int: ...

    @abstractmethod
    def read(self, size: int = 1) -> bytes: ...

    @abstractmethod
    def write(self, data: bytes) -> int | None: ...

    @abstractmethod
    def close(self) -> None: ...
