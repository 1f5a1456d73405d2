"""`finbench merge CAMPAIGN_DIR -o FILE.mcap`: one MCAP file for a campaign (domain.recording.merge)."""

from __future__ import annotations

import os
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
    from bench.outputs import OutputError, check_output
    from domain.recording.merge import is_merged
    from domain.recording.merge import merge as merge_files
    from domain.recording.reader import RecordingError

    try:
        check_output(out, "mcap", "-o")
    except OutputError as exc:
        raise click.ClickException(str(exc)) from None
    if out.suffix.lower() != ".mcap":
        raise click.ClickException(f"{out}: the merged file is MCAP; give -o a name ending in .mcap")
    if Path(os.path.abspath(directory)) in Path(os.path.abspath(out)).parents:
        raise click.ClickException(f"{out} is inside {directory}, the folder being merged (every gait would then be "
                                   "read twice); give -o a path outside it")
    paths = campaign_recordings(directory)
    if not paths:
        raise click.ClickException(f"{directory}: no done gait recordings to merge; run the campaign first")
    merged_in = [p for p in paths if is_merged(p)]
    if merged_in:
        raise click.ClickException(f"{merged_in[0]} is itself a merged campaign file; merge gait recordings only "
                                   "(move it out of the folder first)")
    try:
        for p in paths:
            check_recording(p)  # the journal's sha256: a changed file is refused before it is copied
        merged = merge_files(paths, out)
    except RecordingError as exc:
        raise click.ClickException(str(exc).splitlines()[0]) from None
    except OSError as exc:
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}; give a writable -o path") from None
    click.echo(f"merged {len(merged.gaits)} gaits ({merged.messages} messages) into {out} "
               f"({out.stat().st_size / 1e6:.1f} MB)")
