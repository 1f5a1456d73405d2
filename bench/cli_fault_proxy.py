"""`finbench fault-proxy A B`: forwards bytes between two ports through the fault link (seeded faults both ways)."""

from __future__ import annotations

import math
import os
import pty
import signal
import sys
import time
import tty

import click

from bench.transport.base import TransportError
from bench.transport.faults import FaultSchedule, FaultSpec, parse_fault_options

MAX_LOOPS = 10**12  #: the forwarding loop is bounded (it ends on Ctrl-C, a lost port or --seconds long before)


class _Terminated(Exception):
    """SIGTERM: end the loop like Ctrl-C, so the child device is stopped and the fault stats are printed."""


def _on_sigterm(signum: int, frame: object) -> None:
    raise _Terminated


def _options(**values: object) -> dict[str, str]:
    return {k: str(v) for k, v in values.items() if v is not None}


@click.command("fault-proxy")
@click.argument("device")
@click.argument("host", default="pty")
@click.option("--ber", type=float, help="bit error rate (each bit flips with this probability)")
@click.option("--drop", type=float, help="probability that a byte is lost")
@click.option("--dup", type=float, help="probability that a byte is sent twice")
@click.option("--stall-every", type=int, help="about every N frames from the device, a stall ...")
@click.option("--stall-ms", type=float, help="... of this many milliseconds (default 200)")
@click.option("--fault-dir", type=click.Choice(["both", "rx", "tx"]), help="where byte faults apply (default both)")
@click.option("--seed", type=int, default=0, show_default=True, help="fault seed: the same seed, the same faults")
@click.option("--seconds", type=float, default=0.0, help="stop after this many seconds (0: until Ctrl-C)")
def fault_proxy(device: str, host: str, ber: float | None, drop: float | None, dup: float | None,
                stall_every: int | None, stall_ms: float | None, fault_dir: str | None, seed: int,
                seconds: float) -> None:
    """Open DEVICE (any device URL or serial path) and HOST (a serial path, or `pty`: a new pseudo-terminal whose
    path is printed as `PORT /dev/pts/N`), and forward bytes between them with seeded faults. Disconnects and resets
    are URL options of sim:// (the proxy keeps both ports open)."""
    from bench.transport import open_link
    from bench.transport.faults import FaultLink

    if not (math.isfinite(seconds) and seconds >= 0):  # before the device opens: -1 and nan ran until Ctrl-C
        click.echo(f"finbench fault-proxy: bad --seconds {seconds:g} (a finite number of seconds >= 0; 0: until "
                   "Ctrl-C)", err=True)
        sys.exit(2)
    try:
        spec = parse_fault_options(_options(ber=ber, drop=drop, dup=dup, stall_every=stall_every,
                                            stall_ms=stall_ms, fault_dir=fault_dir), "fault-proxy", seed)
        inner = open_link(device)
    except TransportError as exc:
        click.echo(f"finbench fault-proxy: {exc}", err=True)
        sys.exit(2)
    link = FaultLink(device, inner, FaultSchedule(spec if spec.active else FaultSpec()))
    link.timeout = 0.005
    if host == "pty":
        master, slave = pty.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        click.echo(f"PORT {os.ttyname(slave)}", nl=True)
        sys.stdout.flush()
        read_host = lambda: _read_fd(master)  # noqa: E731
        write_host = lambda data: os.write(master, data)  # noqa: E731
    else:
        try:
            other = open_link(host)
        except TransportError as exc:
            link.close()
            click.echo(f"finbench fault-proxy: {exc}", err=True)
            sys.exit(2)
        other.timeout = 0
        read_host = lambda: other.read(max(1, other.in_waiting))  # noqa: E731
        write_host = other.write
    deadline = time.monotonic() + seconds if seconds > 0 else float("inf")
    signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        for _ in range(MAX_LOOPS):
            if time.monotonic() > deadline:
                break
            data = read_host()
            if data:
                link.write(data)
            got = link.read(4096)
            if got:
                write_host(got)
    except (KeyboardInterrupt, _Terminated):
        pass
    except OSError as exc:
        click.echo(f"finbench fault-proxy: port lost: {exc}", err=True)
        sys.exit(2)
    finally:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM must not cut the cleanup short
        click.echo(f"faults: {link.stats()}", err=True)
        link.close()


def _read_fd(fd: int) -> bytes:
    try:
        return os.read(fd, 4096)
    except (BlockingIOError, OSError):
        return b""
