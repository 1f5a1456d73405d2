"""Reads one per-gait MCAP recording (docs/architecture.md) into numpy arrays, refusing truncated or foreign files."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory

from protocol.messages import SAMPLE_DTYPE

METADATA_NAME = "finbench"
#: the topics extraction reads (the raw byte channels are for replay)
TOPICS = ("/fin/samples", "/fin/events", "/fin/truth", "/fin/tare", "/fin/link", "/fin/gait")
MCAP_MAGIC = b"\x89MCAP0\r\n"
SAMPLE_FIELDS = SAMPLE_DTYPE.names


class RecordingError(Exception):
    """A recording cannot be used; the message names the file, the problem and the fix."""


@dataclass
class Recording:
    """One gait's recording: metadata, commanded gait, raw samples and the per-gait side channels."""

    path: Path
    metadata: dict[str, str]
    gait: dict[str, Any]
    index: np.ndarray  # sample index since device boot (int64)
    t_us: np.ndarray  # device time of each sample (float64, us)
    raw: dict[str, np.ndarray]  # sample field -> array (ADC counts, cdeg, cycle)
    events: list[dict[str, Any]] = field(default_factory=list)
    tare: dict[str, float] | None = None
    truth: list[dict[str, Any]] = field(default_factory=list)
    link: dict[str, int] = field(default_factory=dict)
    recovered: bool = False

    @property
    def calibration(self) -> dict[str, Any]:
        """The calibration the recording carries (JSON in its metadata)."""
        return json.loads(self.metadata.get("calibration", "{}"))

    @property
    def samples_lost(self) -> int:
        """Samples missing between the first and last index (gaps in the index sequence)."""
        if len(self.index) < 2:
            return 0
        return int(self.index[-1] - self.index[0] + 1 - len(np.unique(self.index)))


def _proto_dict(msg: Any) -> dict[str, Any]:
    return {f.name: getattr(msg, f.name) for f in msg.DESCRIPTOR.fields}


class _Collector:
    def __init__(self) -> None:
        self.blocks: list[Any] = []
        self.events: list[dict[str, Any]] = []
        self.truth: list[dict[str, Any]] = []
        self.tare: dict[str, float] | None = None
        self.link: dict[str, int] = {}
        self.gait: dict[str, Any] = {}

    def add(self, topic: str, msg: Any) -> None:
        if topic == "/fin/samples":
            self.blocks.append(msg)
        elif topic == "/fin/events":
            self.events.append(_proto_dict(msg))
        elif topic == "/fin/truth":
            self.truth.append(_proto_dict(msg))
        elif topic == "/fin/tare":
            self.tare = _proto_dict(msg)
        elif topic == "/fin/link":
            self.link = _proto_dict(msg)
        elif topic == "/fin/gait":
            self.gait = _proto_dict(msg)


def _samples(blocks: list[Any]) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    if not blocks:
        empty = {name: np.zeros(0, SAMPLE_DTYPE[name]) for name in SAMPLE_FIELDS}
        return np.zeros(0, np.int64), np.zeros(0), empty
    counts = np.fromiter((len(b.stroke_pot) for b in blocks), int, len(blocks))
    first = np.repeat(np.fromiter((b.first_index for b in blocks), np.int64, len(blocks)), counts)
    t0 = np.repeat(np.fromiter((b.t0_us for b in blocks), np.float64, len(blocks)), counts)
    period = np.repeat(np.fromiter((b.period_us for b in blocks), np.float64, len(blocks)), counts)
    offset = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    total = int(counts.sum())
    raw = {
        name: np.fromiter(chain.from_iterable(getattr(b, name) for b in blocks), SAMPLE_DTYPE[name], total)
        for name in SAMPLE_FIELDS
    }
    index = first + offset
    order = np.argsort(index, kind="stable")
    return index[order], (t0 + offset * period)[order], {k: v[order] for k, v in raw.items()}


def _check_magic(path: Path) -> None:
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(len(MCAP_MAGIC))
        fh.seek(max(0, size - len(MCAP_MAGIC)))
        tail = fh.read()
    if size == 0:
        raise RecordingError(f"{path}: empty file, not a recording; re-record the gait")
    if head != MCAP_MAGIC:
        raise RecordingError(f"{path}: not an MCAP file (bad magic); is it a recording?")
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        raise RecordingError(
            f"{path}: truncated recording (the writer stopped before finishing); "
            "it is skipped; read what was written with --recover"
        )


def _read_seeking(path: Path, col: _Collector) -> dict[str, str]:
    _check_magic(path)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        if reader.get_summary() is None:
            raise RecordingError(f"{path}: recording has no summary section; re-record the gait")
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        for _, channel, _, decoded in reader.iter_decoded_messages(topics=list(TOPICS), log_time_order=False):
            col.add(channel.topic, decoded)
    return meta.get(METADATA_NAME, {})


def _read_recover(path: Path, col: _Collector) -> dict[str, str]:
    meta: dict[str, str] = {}
    with open(path, "rb") as fh:
        reader = NonSeekingReader(fh, decoder_factories=[DecoderFactory()])
        try:
            for record in reader.iter_metadata():
                if record.name == METADATA_NAME:
                    meta = dict(record.metadata)
        except (McapError, EOFError, ValueError):
            pass
    with open(path, "rb") as fh:
        reader = NonSeekingReader(fh, decoder_factories=[DecoderFactory()])
        try:
            for _, channel, _, decoded in reader.iter_decoded_messages(log_time_order=False):
                col.add(channel.topic, decoded)
        except (McapError, EOFError, ValueError):
            pass  # the torn tail of a crashed writer
    return meta


def read_recording(path: str | Path, recover: bool = False) -> Recording:
    """Read a recording; raise RecordingError (one line, naming file and fix) if it is unusable.

    With recover=True a truncated file is read as far as its last complete chunk (for diagnosis only).
    """
    path = Path(path)
    col = _Collector()
    try:
        meta = _read_recover(path, col) if recover else _read_seeking(path, col)
    except RecordingError:
        raise
    except (McapError, EOFError, ValueError, OSError) as exc:
        raise RecordingError(f"{path}: not a readable MCAP recording ({exc}); re-record the gait") from None
    if not meta:
        raise RecordingError(
            f"{path}: no '{METADATA_NAME}' metadata: not a finbench recording (made by another tool?)"
        )
    index, t_us, raw = _samples(col.blocks)
    gait = col.gait or json.loads(meta.get("gait", "{}"))
    return Recording(path, meta, gait, index, t_us, raw, col.events, col.tare, col.truth, col.link, recover)
