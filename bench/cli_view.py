"""`finbench view FILE.mcap`: open a recording in Rerun, or save an .rrd beside it when there is no display."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("path", type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("--save", type=click.Path(dir_okay=False, path_type=Path), help="Write this .rrd instead of spawning.")
def view(path: Path, save: Path | None) -> None:
    """Show a recording's stroke, pitch, forces, currents and power in Rerun."""
    from bench.integrity import check_recording
    from bench.live_view import has_display, view_recording
    from domain.recording.reader import RecordingError

    if save is None and not has_display() and path.with_suffix(".rrd").exists():
        raise click.ClickException(f"{path.with_suffix('.rrd')} exists and there is no display; pass --save "
                                   f"{path.with_suffix('.rrd')} to replace it, or --save NEW.rrd")
    try:
        check_recording(path)  # a done gait of a campaign directory: its sha256 in the journal
        out = view_recording(path, save)
    except RecordingError as exc:
        raise click.ClickException(str(exc)) from None
    if out is not None:
        click.echo(f"wrote {out}; open it with `rerun {out}`")
