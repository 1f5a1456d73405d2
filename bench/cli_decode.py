"""`finbench decode FILE`: a raw serial byte capture to JSON lines, with a frame/error summary on stderr."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import IO

import click

from protocol.framing import ERROR_KINDS, Frame, FrameDecoder

CHUNK = 1 << 20


def frame_record(frame: Frame) -> dict:
    """One decoded frame as a JSON-ready dict."""
    return {"type": frame.name, "type_id": frame.type, "seq": frame.seq, "fields": frame.message.to_dict()}


def decode_stream(src: IO[bytes], out: IO[str], decoder: FrameDecoder) -> None:
    """Decode every frame from src and write one JSON line per frame to out."""
    while chunk := src.read(CHUNK):
        for frame in decoder.feed(chunk):
            out.write(json.dumps(frame_record(frame), separators=(",", ":")) + "\n")


def summary_line(decoder: FrameDecoder) -> str:
    """Human summary: frames, bytes, and each error kind."""
    errors = ", ".join(f"{k} {decoder.errors[k]}" for k in ERROR_KINDS)
    return f"{decoder.frames} frames from {decoder.bytes_in} bytes; errors: {errors}"


@click.command()
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path, allow_dash=True))
def decode(file: Path) -> None:
    """Decode a raw serial byte capture FILE ('-' for stdin) to JSON lines, one message per line.

    A summary of frames and of each error kind (framing, length, crc, unknown_type, sequence_gap) goes to
    stderr. Corrupt bytes are counted, not fatal: the exit status is 0 unless FILE cannot be read.
    """
    decoder = FrameDecoder()
    try:
        if str(file) == "-":
            decode_stream(sys.stdin.buffer, sys.stdout, decoder)
        else:
            with open(file, "rb") as src:
                decode_stream(src, sys.stdout, decoder)
    except BrokenPipeError:
        raise  # the reader of stdout went away (`| head -1`): click ends quietly, exit 1
    except OSError as exc:
        raise click.ClickException(f"cannot read {file}: {exc.strerror or exc}") from None
    click.echo(summary_line(decoder), err=True)
