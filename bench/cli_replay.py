"""`finbench replay PATH [--speed X|max]`: serve a recording as a device on a pseudo-terminal, printing the port."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import click


@click.command()
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--speed", default="1", show_default=True,
              help="Times the recorded pace (a positive number), or max: as fast as the host reads.")
def replay(path: Path, speed: str) -> None:
    """Serve PATH (a campaign directory or one .mcap) as the device that recorded it, until Ctrl-C."""
    from bench.replay.pty_server import PtyServer
    from bench.replay.script import ScriptError, load
    from bench.transport.base import TransportError
    from bench.transport.replay import parse_speed

    try:
        rate = parse_speed(speed, "--speed")
        script = load(path)
    except (ScriptError, TransportError) as exc:
        raise click.ClickException(str(exc)) from None
    server = PtyServer(script, rate, on_refused=lambda line: click.echo(f"refused: {line}", err=True))
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    click.echo(f"PORT {server.port}")
    click.echo(f"serving {len(script.gaits)} gaits of {path} at speed {speed}; device URL {server.port}; "
               "Ctrl-C stops", err=True)
    sys.stdout.flush()
    try:
        server.serve(until=lambda: bool(stop))
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
