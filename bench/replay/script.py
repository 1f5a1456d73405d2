"""Recordings -> a replay script: device->host byte chunks with log times, the host commands that gate them.

A campaign directory is read through its journal (gaits `done`, in plan order); one .mcap file is a one-gait
campaign. Per gait, /raw/rx is cut into the chunks the host read, each chunk into frames (re-encoded later with the
mock's own sequence numbers) and raw bytes (anything that did not decode stays byte-exact: recorded line noise is
replayed as such). A chunk may go out only after the host has sent every command the recording's host had written
before reading it (`needs`); heartbeats are not commands. Samples the host consumed in a gait but read before that
gait's recording began (the first gait of a session: read while connecting) become a pre-roll of that gait.
"""

from __future__ import annotations

from bisect import bisect_left
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from bench import journal as jn
from bench.integrity import check_recording
from domain.recording.reader import RecordingError, read_recording
from protocol.framing import FrameDecoder
from protocol.messages import SAMPLE_DTYPE, Heartbeat, Samples, SetGait

SIDE_TOPICS = ("/fin/samples", "/fin/gait")


class ScriptError(ValueError):
    """A path cannot be replayed; the message names it and the fix."""


@dataclass(frozen=True)
class RecordedFrame:
    """A device frame as recorded: type, the device's sequence number, payload, and the gait it belongs to."""

    type: int
    seq: int
    payload: bytes
    gait: int


@dataclass(frozen=True)
class Command:
    """A host command the recording's host sent (heartbeats excluded), matched by type and payload."""

    type: int
    seq: int
    payload: bytes
    name: str
    log_ns: int
    gait: int


#: a chunk piece: raw bytes, or (frame number, start, end) within that frame's COBS body (end -1: to its end)
Piece = bytes | tuple[int, int, int]


@dataclass
class Chunk:
    """Bytes the device sent that the host read in one go, at host log time `log_ns`; released once the host has
    sent `needs` commands (counted over the whole script)."""

    log_ns: int
    pieces: list[Piece]
    needs: int
    gait: int


@dataclass
class GaitSource:
    """One recording in replay order."""

    gait_id: str
    path: Path
    set_gait: SetGait | None
    first_command: int  #: index of its first command in Script.commands
    preroll: list[RecordedFrame] = field(default_factory=list)  #: SAMPLES read before its recording began


@dataclass
class Script:
    """Everything the mock serves, in order."""

    source: str
    gaits: list[GaitSource]
    frames: list[RecordedFrame]
    chunks: list[Chunk]
    commands: list[Command]
    metadata: dict[str, str]
    campaign_text: str

    def describe_gaits(self, limit: int = 6) -> str:
        """The gait ids it holds, shortened for a one-line message."""
        ids = [g.gait_id for g in self.gaits]
        return ", ".join(ids[:limit]) + (f", ... ({len(ids)} in all)" if len(ids) > limit else "")


def recording_paths(path: Path) -> list[Path]:
    """The recordings a replay serves: one .mcap file, or a campaign directory's `done` gaits in plan order."""
    if path.is_file():
        if path.suffix != ".mcap":
            raise ScriptError(f"{path}: not a recording; give a campaign directory or one .mcap file")
        return [path]
    if not path.is_dir():
        raise ScriptError(f"{path}: no such recording; give a campaign directory or one .mcap file")
    if not (path / jn.JOURNAL_NAME).exists():
        raise ScriptError(f"{path}: no {jn.JOURNAL_NAME}, not a campaign directory; give a directory made by "
                          "`finbench run` or one .mcap file")
    try:
        state = jn.read(path)
    except jn.JournalError as exc:
        raise ScriptError(str(exc)) from None
    done = sorted((e for e in state.gaits.values() if e.state == "done"), key=lambda e: e.index)
    if not done:
        raise ScriptError(f"{path}: the journal has no finished gait to replay")
    return [path / e.file for e in done]


def _split(stream: bytes, gait: int, frames: list[RecordedFrame], decoder: FrameDecoder) -> list[tuple[int, int, int]]:
    """Segments (start, end, frame number or -1 for raw bytes) covering the stream."""
    segs: list[tuple[int, int, int]] = []
    pos, n = 0, len(stream)
    while pos < n:
        if stream[pos] == 0:
            end = pos + 1
            while end < n and stream[end] == 0:
                end += 1
            segs.append((pos, end, -1))
            pos = end
            continue
        end = stream.find(b"\x00", pos)
        if end < 0:  # an incomplete frame at the very end: bytes as they were
            segs.append((pos, n, -1))
            break
        got = decoder.feed(b"\x00" + stream[pos:end] + b"\x00")
        if got:
            f = got[0]
            segs.append((pos, end, len(frames)))
            frames.append(RecordedFrame(f.type, f.seq, f.payload, gait))
        else:
            segs.append((pos, end, -1))
        pos = end
    return segs


def _pieces(stream: bytes, segs: list[tuple[int, int, int]], lo: int, hi: int, si: int) -> tuple[list[Piece], int]:
    """Pieces of stream[lo:hi] given segments; si: the first segment that may overlap. Returns the next si."""
    out: list[Piece] = []
    while si < len(segs) and segs[si][0] < hi:
        start, end, fno = segs[si]
        a, b = max(start, lo), min(end, hi)
        if a < b:
            out.append(stream[a:b] if fno < 0 else (fno, a - start, -1 if b == end else b - start))
        if end <= hi:
            si += 1
        else:
            break
    return out, si


def _preroll(rec: object, first_rx_index: int | None, gait: int, seen: set[int]) -> list[RecordedFrame]:
    """SAMPLES blocks the host consumed in this gait that no recorded /raw/rx carried (read before the tap)."""
    blocks, index, raw = rec.blocks, rec.index, rec.raw  # type: ignore[attr-defined]
    out: list[RecordedFrame] = []
    pos = 0
    for b in blocks:
        first, count = int(b["first_index"]), int(b["count"])
        if first_rx_index is not None and first >= first_rx_index:
            break
        if first in seen:
            continue
        pos = int(np.searchsorted(index, first))
        rows = np.zeros(count, SAMPLE_DTYPE)
        for name in SAMPLE_DTYPE.names:
            rows[name] = raw[name][pos:pos + count]
        msg = Samples(first_index=first, t0_us=int(b["t0_us"]), period_us=int(b["period_us"]), samples=rows)
        out.append(RecordedFrame(Samples.TYPE, -1, msg.encode(), gait))
    return out


def load(path: str | Path, source: str | None = None) -> Script:
    """Build the script for a campaign directory or one .mcap file; ScriptError names the path and the fix."""
    path = Path(path)
    source = source or str(path)
    frames: list[RecordedFrame] = []
    chunks: list[Chunk] = []
    commands: list[Command] = []
    gaits: list[GaitSource] = []
    metadata: dict[str, str] = {}
    campaign_text = ""
    seen_blocks: set[int] = set()
    for gi, file in enumerate(recording_paths(path)):
        try:
            check_recording(file)  # a done gait of a campaign directory: its sha256 in the journal
            rec = read_recording(file, wire=True, attachments=True, topics=SIDE_TOPICS)
        except RecordingError as exc:
            raise ScriptError(f"{exc} (cannot replay it)") from None
        if not rec.wire.get("rx"):
            raise ScriptError(f"{file}: no /raw/rx bytes, so nothing to replay; record it with `finbench run`")
        metadata = metadata or rec.metadata
        campaign_text = campaign_text or rec.attachments.get("campaign.toml", b"").decode()
        host = FrameDecoder()
        first_command = len(commands)
        set_gait = None
        for log_ns, data in rec.wire.get("tx", []):
            for f in host.feed(data):
                if f.type == Heartbeat.TYPE:
                    continue
                commands.append(Command(f.type, f.seq, f.payload, f.name, log_ns, gi))
                if isinstance(f.message, SetGait) and set_gait is None:
                    set_gait = f.message
        cmd_times = [c.log_ns for c in commands[first_command:]]
        stream = b"".join(d for _, d in rec.wire["rx"])
        first_frame = len(frames)
        segs = _split(stream, gi, frames, FrameDecoder())
        rx_samples = [Samples.decode(f.payload).first_index for f in frames[first_frame:] if f.type == Samples.TYPE]
        preroll = _preroll(rec, rx_samples[0] if rx_samples else None, gi, seen_blocks)
        seen_blocks.update(rx_samples)
        pos, si = 0, 0
        for log_ns, data in rec.wire["rx"]:
            pieces, si = _pieces(stream, segs, pos, pos + len(data), si)
            pos += len(data)
            chunks.append(Chunk(log_ns, pieces, first_command + bisect_left(cmd_times, log_ns), gi))
        gaits.append(GaitSource(rec.metadata.get("gait_id", file.stem), file, set_gait, first_command, preroll))
    return Script(source, gaits, frames, chunks, commands, metadata, campaign_text)
