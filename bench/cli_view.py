"""`finbench view FILE.mcap | CAMPAIGN_DIR`: open recordings in Rerun with finbench's blueprint, or save an .rrd
beside them when there is no display."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("path", type=click.Path(exists=True, path_type=Path))
@click.option("--save", type=click.Path(dir_okay=False, path_type=Path), help="Write this .rrd instead of spawning.")
def view(path: Path, save: Path | None) -> None:
    """Show a recording's stroke and pitch (commanded over measured), forces, currents, power and events in Rerun;
    given a campaign directory, every done gait of it on one timeline (each gait's start in the gait log)."""
    from bench.cli_merge import campaign_recordings
    from bench.integrity import check_recording
    from bench.live_view import has_display, view_recordings
    from domain.calibration import CalibrationError
    from domain.recording.reader import RecordingError

    default = path / "campaign.rrd" if path.is_dir() else path.with_suffix(".rrd")
    if save is not None or not has_display():
        from bench.outputs import OutputError, check_output

        try:
            check_output(save or default, "rrd", "--save", owned=(default,))
        except OutputError as exc:
            raise click.ClickException(str(exc)) from None
    if path.is_dir():
        paths = campaign_recordings(path)
        if not paths:
            raise click.ClickException(f"{path}: no gait recordings to view; give a campaign directory or a .mcap")
    else:
        paths = [path]
    if save is None and not has_display() and default.exists():
        raise click.ClickException(f"{default} exists and there is no display; pass --save {default} to replace "
                                   "it, or --save NEW.rrd")
    skipped: list[str] | None = [] if path.is_dir() else None  # a campaign: a damaged gait is skipped, reported
    try:
        kept = []
        for p in paths:
            try:
                check_recording(p)  # a done gait of a campaign directory: its sha256 in the journal
                kept.append(p)
            except RecordingError as exc:
                if skipped is None:
                    raise
                skipped.append(str(exc).splitlines()[0])
        if not kept:
            raise RecordingError(f"{path}: every recording is damaged or changed (listed above); nothing to view")
        out = view_recordings(kept, save, default, skipped)
    except (RecordingError, CalibrationError, OSError) as exc:
        raise click.ClickException(str(exc).splitlines()[0]) from None
    finally:  # the skipped gaits are named whether the view was written or not
        for line in skipped or []:
            click.echo(f"skipped {line}", err=True)
    shown = len(paths) - len(skipped or [])
    if out is not None:
        click.echo(f"wrote {out} ({shown} recording(s)" + (f"; {len(skipped)} damaged skipped, listed above"
                                                             if skipped else "") + f"); open it with `rerun {out}`")
