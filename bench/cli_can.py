"""`finbench can-export RECORDING -o X.blf|.asc`: a recording's raw CAN frames through python-can's log writers."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import can
import click

from bench.transport.can_bus import to_message
from domain.recording.can_frames import CapturedFrame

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
@click.argument("recording", required=False, type=click.Path(dir_okay=False, exists=True, path_type=Path))
@click.option("-o", "--out", type=click.Path(dir_okay=False, path_type=Path),
              help="X.blf or X.asc (python-can's writers)")
@click.option("--dbc", "dbc", type=click.Path(dir_okay=False, path_type=Path),
              help="Also (or only) write a DBC of the CAN ids and segment layout (node and FD from RECORDING).")
@click.option("--node", type=click.IntRange(1, 63), help="Fin node of the DBC (default: RECORDING's, else 1).")
@click.option("--fd/--classic", "fd", default=None, help="CAN FD (64-byte) or classic (8) segments in the DBC.")
@click.option("--block-samples", type=click.IntRange(1, 40), help="SAMPLES block size the DBC describes "
              "(default: RECORDING's, else 20).")
def can_export(recording: Path | None, out: Path | None, dbc: Path | None, node: int | None, fd: bool | None,
               block_samples: int | None) -> None:
    """Export the raw CAN frames recorded in RECORDING (an MCAP file) to BLF or ASC, and/or write a DBC (--dbc)."""
    if out is None and dbc is None:
        raise click.ClickException("nothing to write: give -o X.blf|X.asc (with RECORDING) and/or --dbc X.dbc")
    if out is not None and recording is None:
        raise click.ClickException("-o exports a recording's frames: give the RECORDING too")
    from bench.outputs import OutputError, check_output

    try:
        if out is not None:
            check_output(out, "blf", "-o")
        if dbc is not None:
            check_output(dbc, "dbc", "--dbc")
    except OutputError as exc:
        raise click.ClickException(str(exc)) from None
    if out is not None and out.suffix.lower() not in SUFFIXES:
        raise click.ClickException(f"{out}: unsupported suffix (use {' or '.join(SUFFIXES)})")
    if out is not None:
        assert recording is not None
        _export(recording, out)
    if dbc is not None:
        _write_dbc(dbc, recording, node, fd, block_samples)


def checked_frames(recording: Path) -> list[CapturedFrame]:
    """The recording's CAN frames once its magic, CRCs and journal sha256 are checked (the reader's checks);
    RecordingError (one line naming the file) otherwise. Each frame's timestamp is its MCAP log time: the device
    timeline every other channel is on (format 2), not the host's receive time."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    from bench.integrity import check_recording
    from domain.recording.can_frames import TOPIC, CanFrame
    from domain.recording.reader import RecordingError, _check_magic, check_crcs

    data = recording.read_bytes()
    _check_magic(recording, data)
    check_crcs(recording, data)
    check_recording(recording)
    out = []
    try:
        import io

        for _, _, message in make_reader(io.BytesIO(data), validate_crcs=True).iter_messages(topics=[TOPIC]):
            f = CanFrame.FromString(message.data)
            out.append(CapturedFrame(message.log_time / 1e9, f.direction, f.can_id, bytes(f.data), f.fd))
    except (McapError, ValueError) as exc:
        raise RecordingError(f"{recording}: unreadable recording ({type(exc).__name__}: {exc}); "
                             "re-record it") from None
    return out


def _export(recording: Path, out: Path) -> None:
    from domain.recording.reader import RecordingError

    try:
        frames = checked_frames(recording)
    except RecordingError as exc:
        raise click.ClickException(str(exc).splitlines()[0]) from None
    if not frames:
        raise click.ClickException(f"{recording}: no CAN frames recorded (it was not made over can://); export a "
                                   "recording made with a can:// device (nothing was written)")
    try:
        n = write_frames(frames, out)
    except OSError as exc:
        out.unlink(missing_ok=True)
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}; choose a writable -o path") from None
    click.echo(f"wrote {n} frames to {out}")


def _write_dbc(path: Path, recording: Path | None, node: int | None, fd: bool | None,
               block_samples: int | None) -> None:
    """The DBC (bench.can_dbc), its node, FD and block size from the recording's device URL and INFO when given."""
    from bench import can_dbc

    if recording is not None:
        from bench.transport import TransportError
        from bench.transport.can import parse_can_url
        from domain.recording.reader import RecordingError, read_recording

        try:
            meta = read_recording(recording, topics=()).metadata
        except RecordingError as exc:
            raise click.ClickException(str(exc)) from None
        url = meta.get("device_url", "")
        if url.startswith("can://"):
            try:
                _, _, rec_node, rec_fd, _ = parse_can_url(url)
            except TransportError:
                rec_node, rec_fd = 1, False
            node = rec_node if node is None else node
            fd = rec_fd if fd is None else fd
        if block_samples is None:
            import json

            block_samples = int(json.loads(meta.get("campaign", "{}")).get("block_samples", 20) or 20)
    try:
        path.write_text(can_dbc.generate(node or 1, block_samples or 20, bool(fd)), encoding="utf-8")
    except OSError as exc:
        raise click.ClickException(f"cannot write {path}: {exc.strerror or exc}; give a writable --dbc path") from None
    click.echo(f"wrote the DBC for node {node or 1} ({'CAN FD' if fd else 'classic CAN'}, SAMPLES of "
               f"{block_samples or 20}) to {path}")
