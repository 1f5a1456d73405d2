"""`finbench can-export RECORDING -o X.blf|.asc`: a recording's raw CAN frames through python-can's log writers."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from pathlib import Path

import can
import click

from bench.transport.can_bus import to_message
from domain.recording.can_frames import CapturedFrame, read_can_frames

SUFFIXES = (".blf", ".asc")


def write_frames(frames: Iterable[CapturedFrame], out: Path) -> int:
    """Writes frames with python-can's writer for the suffix (BLF or ASC); returns how many."""
    if out.suffix.lower() not in SUFFIXES:
        raise click.ClickException(f"{out}: unsupported suffix (use {' or '.join(SUFFIXES)})")
    n = 0
    with can.Logger(str(out)) as writer:
        for frame in frames:
            writer.on_message_received(to_message(frame))
            n += 1
    return n


@click.command("can-export")
@click.argument("recording", type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False, path_type=Path),
              help="X.blf or X.asc (python-can's writers)")
def can_export(recording: Path, out: Path) -> None:
    """Export the raw CAN frames recorded in RECORDING (an MCAP file) to BLF or ASC."""
    frames = read_can_frames(recording)
    if not frames:
        click.echo(f"{recording}: no CAN frames recorded (was it made over can://?)", err=True)
        sys.exit(2)
    if out.exists():
        raise click.ClickException(f"{out} exists: choose another name (nothing overwritten)")
    if out.suffix.lower() not in SUFFIXES:
        raise click.ClickException(f"{out}: unsupported suffix (use {' or '.join(SUFFIXES)})")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)  # -o newdir/x.blf makes newdir
        n = write_frames(frames, out)
    except OSError as exc:
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}; choose a writable -o path") from None
    click.echo(f"wrote {n} frames to {out}")
