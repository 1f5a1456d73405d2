"""`finbench sim`: the simulated bench on a pseudo-terminal: prints its port and serves client sessions one after
another until Ctrl-C (or SIGTERM). Each session starts from a fresh device state: fin-sim is restarted when a client
closes the port (bench.transport.sim_server)."""

from __future__ import annotations

import signal
import sys

import click

from bench.transport import TransportError, parse_sim_url, sim_materials


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


@click.command()
@click.option("--material", "-m", required=True, help=f"fin material: {', '.join(sim_materials())}")
@click.option("--seed", "-s", default=1, show_default=True, type=int, help="plant seed (same seed, same bytes)")
@click.option("--speed", "-x", default="max", show_default=True,
              help="simulated seconds per wall second, or max (lockstep: as fast as the host consumes)")
def sim(material: str, seed: int, speed: str) -> None:
    """Serve fin-sim for MATERIAL on a pseudo-terminal and print its path; connect with it as the device (a serial
    port: `--device /dev/pts/N`) as often as you like: each client session gets a fresh device. Ctrl-C stops it."""
    from bench.transport.sim_server import SimServer

    try:
        material, options = parse_sim_url(f"sim://{material}?seed={seed}&speed={speed}")
        server = SimServer(material, options, on_event=lambda line: click.echo(f"finbench sim: {line}", err=True))
    except TransportError as exc:
        click.echo(f"finbench sim: {exc}", err=True)
        sys.exit(2)
    click.echo(server.port)
    sys.stdout.flush()
    click.echo(f"fin-sim {material} seed {seed} speed {speed} on {server.port}: serves one client session after "
               "another, each from a fresh device; Ctrl-C stops it", err=True)
    try:
        signal.signal(signal.SIGTERM, _interrupt)
        server.serve()
    except KeyboardInterrupt:
        pass
    finally:
        server.close()
    click.echo(f"finbench sim: stopped after {server.sessions} client session(s)", err=True)
