"""`finbench merge CAMPAIGN_DIR -o FILE.mcap`: one MCAP file for a campaign (domain.recording.merge)."""

from __future__ import annotations

from pathlib import Path

import click


def campaign_recordings(directory: Path) -> list[Path]:
    """The done recordings of a campaign directory in campaign order (its journal), else every *.mcap, sorted."""
    from bench import journal as jn

    try:
        state = jn.read(directory)
    except jn.JournalError:
        return sorted(p for p in directory.glob("*.mcap") if not p.name.startswith("."))
    done = sorted((e for e in state.gaits.values() if e.state == "done" and e.file), key=lambda e: e.index)
    return [directory / e.file for e in done]


@click.command()
@click.argument("directory", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--out", "out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="The merged file to write (refused if it exists).")
def merge(directory: Path, out: Path) -> None:
    """Merge every done gait recording of the campaign in DIRECTORY into one MCAP file (every message, schema,
    metadata record and attachment), for tools that open one file at a time; `finbench extract FILE` reads it."""
    from bench.integrity import check_recording
    from domain.recording.merge import merge as merge_files
    from domain.recording.reader import RecordingError

    if out.exists():
        raise click.ClickException(f"{out} exists; give another -o or delete it first (nothing was overwritten)")
    if not out.parent.is_dir():
        raise click.ClickException(f"{out.parent} is not a directory; create it or give another -o")
    paths = campaign_recordings(directory)
    if not paths:
        raise click.ClickException(f"{directory}: no done gait recordings to merge; run the campaign first")
    try:
        for p in paths:
            check_recording(p)  # the journal's sha256: a changed file is refused before it is copied
        merged = merge_files(paths, out)
    except (RecordingError, OSError) as exc:
        raise click.ClickException(str(exc).splitlines()[0]) from None
    click.echo(f"merged {len(merged.gaits)} gaits ({merged.messages} messages) into {out} "
               f"({out.stat().st_size / 1e6:.1f} MB)")
