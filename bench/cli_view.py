"""`finbench view FILE.mcap`: open a recording in Rerun, or save an .rrd beside it when there is no display."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("path", type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("--save", type=click.Path(dir_okay=False, path_type=Path), help="Write this .rrd instead of spawning.")
def view(path: Path, save: Path | None) -> None:
    """Show a recording's stroke, pitch, forces, currents and power in Rerun."""
    from bench.live_view import view_recording
    from domain.recording.reader import RecordingError

    try:
        out = view_recording(path, save)
    except RecordingError as exc:
        raise click.ClickException(str(exc)) from None
    if out is not None:
        click.echo(f"wrote {out}; open it with `rerun {out}`")
