"""`finbench sim`: starts the simulated bench (fin-sim) on a pseudo-terminal, prints its port and waits for Ctrl-C."""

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
    """Run fin-sim for MATERIAL and print the port path; connect with sim's URL or any serial tool."""
    from bench.transport import SimProcess

    try:
        material, options = parse_sim_url(f"sim://{material}?seed={seed}&speed={speed}")
        proc = SimProcess(material, options)
    except TransportError as exc:
        click.echo(f"finbench sim: {exc}", err=True)
        sys.exit(2)
    click.echo(proc.port)
    click.echo(f"fin-sim {material} seed {seed} speed {speed}: Ctrl-C stops it", err=True)
    try:
        signal.signal(signal.SIGTERM, _interrupt)
        proc.process.wait()
    except KeyboardInterrupt:
        pass
    finally:
        proc.stop()
    if proc.process.returncode not in (0, -signal.SIGTERM, None):
        sys.exit(proc.process.returncode)
