"""fin-bus launched as a child process: several simulated fin nodes on one bus, an slcan adapter on a pty."""

from __future__ import annotations

import os
from pathlib import Path

from bench.transport.base import TransportError
from bench.transport.child import PortProcess
from bench.transport.sim import REPO
from domain.materials import MATERIALS_DIR

FIN_BUS_DEFAULT = REPO / "firmware" / "build" / "fin-bus"
#: slcan ports served by a running fin-bus: links to them are lockstep (no wall-clock keep-alives)
SIMULATED_PORTS: set[str] = set()


def fin_bus_path() -> Path:
    """The fin-bus executable: $FINBENCH_FIN_BUS or firmware/build/fin-bus in this checkout."""
    return Path(os.environ.get("FINBENCH_FIN_BUS", FIN_BUS_DEFAULT))


class FinBus:
    """A running fin-bus: nodes {id: (material, seed)}, its slcan pty in `port`; url(node) names a node's link."""

    def __init__(self, nodes: dict[int, tuple[str, int]], fd: bool = False, grace_ms: int | None = None) -> None:
        exe = fin_bus_path()
        if not exe.exists():
            raise TransportError(f"{exe} not found: run `make -C firmware host` (or set FINBENCH_FIN_BUS)")
        args = [str(exe), "--materials-dir", str(MATERIALS_DIR)]
        for node, (material, seed) in nodes.items():
            args += ["--node", f"{node}:{material}:{seed}"]
        if fd:
            args.append("--fd")
        if grace_ms is not None:
            args += ["--grace-ms", str(grace_ms)]
        self.fd = fd
        self.nodes = dict(nodes)
        self._child = PortProcess(args, "fin-bus")
        self.process = self._child.process
        self.port = self._child.port
        SIMULATED_PORTS.add(self.port)

    def url(self, node: int) -> str:
        """The can:// URL of one node on this bus."""
        return f"can://slcan/{self.port}?node={node}" + ("&fd=1" if self.fd else "")

    def stop(self) -> None:
        """Terminates fin-bus (kills it if it does not exit within 5 s)."""
        self._child.stop()

    def __enter__(self) -> FinBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
