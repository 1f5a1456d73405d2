"""The recording reader, the only one (docs/architecture.md): samples as numpy, side channels, wire bytes.

Extraction reads the default topic set fast; `wire=True` adds every raw byte chunk with its host log time (replay),
`validate=True` reads every message and checks the counts against the file's summary (the bench's integrity check),
`recover=True` reads a truncated file as far as its last complete chunk.

Every read checks the file's CRCs first (docs/reliability.md, "Integrity"): the data-section CRC (DataEnd) and the
summary CRC (Footer) over the whole file, then each chunk's CRC as the mcap library decompresses it
(`validate_crcs=True`). A CRC of 0 means "not computed" (MCAP's rule; recordings made before the data-section CRC
was switched on have 0 there and are checked by their chunk and summary CRCs). A damaged file is one RecordingError
line naming the file and what is wrong, never a decoder's traceback.
"""

from __future__ import annotations

import io
import json
import struct
import zlib
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from itertools import chain
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import NonSeekingReader, make_reader
from mcap.stream_reader import CRCValidationError
from mcap_protobuf.decoder import DecoderFactory

from domain.recording import FORMAT_VERSION, METADATA_NAME, fast_read
from domain.recording.timeline import Timeline
from protocol.messages import SAMPLE_DTYPE

#: the topics extraction reads (the raw byte channels are for replay)
TOPICS = ("/fin/samples", "/fin/events", "/fin/truth", "/fin/tare", "/fin/link", "/fin/gait")
WIRE_TOPICS = ("/raw/tx", "/raw/rx")
MCAP_MAGIC = b"\x89MCAP0\r\n"
SAMPLE_FIELDS = SAMPLE_DTYPE.names
#: one row per SAMPLES block, in file order (Recording.blocks)
BLOCK_DTYPE = np.dtype([("first_index", "<i8"), ("t0_us", "<u8"), ("period_us", "<u4"), ("count", "<u4")])


class RecordingError(ValueError):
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
    status: list[dict[str, Any]] = field(default_factory=list)
    attachments: dict[str, bytes] = field(default_factory=dict)  #: name -> data (e.g. campaign.toml)
    message_counts: dict[str, int] = field(default_factory=dict)  #: topic -> messages read
    messages: dict[str, list[Any]] = field(default_factory=dict)  #: side topic -> decoded protobuf messages
    wire: dict[str, list[tuple[int, bytes]]] = field(default_factory=dict)  #: "tx"/"rx" -> [(host time ns, chunk)]
    blocks: np.ndarray = field(default_factory=lambda: np.zeros(0, BLOCK_DTYPE))  #: the SAMPLES blocks, file order

    @property
    def timeline(self) -> Timeline | None:
        """Device time -> log time (format 2); None for a format-1 file, whose log_time was the host's read time."""
        return Timeline.from_metadata(self.metadata)

    @property
    def calibration(self) -> dict[str, Any]:
        """The calibration the recording carries (JSON in its metadata)."""
        return json.loads(self.metadata.get("calibration", "{}"))

    @property
    def samples_lost(self) -> int:
        """Samples missing between the first and last index (gaps in the index sequence)."""
        if len(self.index) < 2:
            return 0
        idx = self.index
        steps = np.diff(idx)
        distinct = 1 + np.count_nonzero(steps) if np.all(steps >= 0) else len(np.unique(idx))  # sorted: no sort
        return int(idx[-1] - idx[0] + 1 - distinct)

    def wire_bytes(self, direction: str) -> bytes:
        """The whole byte stream of one direction ("tx" host->device, "rx" device->host); needs wire=True."""
        return b"".join(data for _, data in self.wire.get(direction, []))

    def sample_rows(self) -> np.ndarray:
        """The samples as SAMPLE_DTYPE rows in index order (the wire layout)."""
        rows = np.zeros(len(self.index), SAMPLE_DTYPE)
        for name in SAMPLE_FIELDS:
            rows[name] = self.raw[name]
        return rows


def _proto_dict(msg: Any) -> dict[str, Any]:
    return {f.name: getattr(msg, f.name) for f in msg.DESCRIPTOR.fields}


class _Collector:
    def __init__(self, wire: bool) -> None:
        self.blocks: list[Any] = []
        self.events: list[dict[str, Any]] = []
        self.truth: list[dict[str, Any]] = []
        self.status: list[dict[str, Any]] = []
        self.tare: dict[str, float] | None = None
        self.link: dict[str, int] = {}
        self.gait: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.messages: dict[str, list[Any]] = {}
        self.wire: dict[str, list[tuple[int, bytes]]] = {"tx": [], "rx": []} if wire else {}
        self.want_wire = wire
        self.fast: tuple[dict[str, np.ndarray], dict[str, np.ndarray], np.ndarray] | None = None  #: fast_read's

    def needs_decoding(self, topic: str) -> bool:
        return self.want_wire or topic not in WIRE_TOPICS

    def add(self, topic: str, msg: Any, log_time_ns: int) -> None:
        self.counts[topic] = self.counts.get(topic, 0) + 1
        if msg is None:
            return
        if topic == "/fin/samples":
            self.blocks.append(msg)
            return
        if topic in WIRE_TOPICS:
            self.wire[topic[5:]].append((log_time_ns, msg.data))
            return
        self.messages.setdefault(topic, []).append(msg)
        if topic == "/fin/events":
            self.events.append(_proto_dict(msg))
        elif topic == "/fin/truth":
            self.truth.append(_proto_dict(msg))
        elif topic == "/fin/status":
            self.status.append(_proto_dict(msg))
        elif topic == "/fin/tare":
            self.tare = _proto_dict(msg)
        elif topic == "/fin/link":
            self.link = _proto_dict(msg)
        elif topic == "/fin/gait":
            self.gait = _proto_dict(msg)


def _block_table(blocks: list[Any]) -> np.ndarray:
    table = np.zeros(len(blocks), BLOCK_DTYPE)
    for i, b in enumerate(blocks):
        table[i] = (b.first_index, b.t0_us, b.period_us, len(b.stroke_pot))
    return table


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


#: MCAP record sizes: Footer (opcode, length, summary_start, summary_offset_start, summary_crc), DataEnd (+ crc)
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
DATA_END_SIZE = 1 + 8 + 4
OP_FOOTER, OP_DATA_END = 0x02, 0x0F


def _damaged(path: Path, what: str) -> RecordingError:
    return RecordingError(f"{path}: damaged recording ({what}); restore it from a backup or re-run this gait")


def check_crcs(path: Path, data: bytes) -> None:
    """Check the whole-file CRCs of a complete MCAP file held in `data`: the summary CRC in the Footer and the
    data-section CRC in DataEnd (each where the writer computed one, i.e. not 0). Raises RecordingError."""
    size = len(data)
    footer_at = size - len(MCAP_MAGIC) - FOOTER_SIZE
    if footer_at < len(MCAP_MAGIC) or data[footer_at] != OP_FOOTER:
        raise _damaged(path, "no footer record before the closing magic")
    length, summary_start, _offsets, summary_crc = struct.unpack_from("<QQQI", data, footer_at + 1)
    if length != FOOTER_SIZE - 9 or (summary_start and not len(MCAP_MAGIC) <= summary_start <= footer_at):
        raise _damaged(path, "footer fields out of range")
    summary_from = summary_start or footer_at
    if summary_crc and zlib.crc32(memoryview(data)[summary_from:size - len(MCAP_MAGIC) - 4]) != summary_crc:
        raise _damaged(path, "summary CRC mismatch")
    data_end_at = summary_from - DATA_END_SIZE
    if data_end_at < len(MCAP_MAGIC) or data[data_end_at] != OP_DATA_END:
        raise _damaged(path, "no DataEnd record where the summary starts")
    (data_crc,) = struct.unpack_from("<I", data, data_end_at + 9)
    if data_crc and zlib.crc32(memoryview(data)[:data_end_at]) != data_crc:
        raise _damaged(path, "data section CRC mismatch")


def _check_magic(path: Path, data: bytes | None = None) -> None:
    if data is None:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            head = fh.read(len(MCAP_MAGIC))
            fh.seek(max(0, size - len(MCAP_MAGIC)))
            tail = fh.read()
    else:
        size, head, tail = len(data), data[:len(MCAP_MAGIC)], data[-len(MCAP_MAGIC):]
    if size == 0:
        raise RecordingError(f"{path}: empty file, not a recording; re-record the gait")
    if head != MCAP_MAGIC:
        raise RecordingError(f"{path}: not an MCAP file (bad magic); is it a recording?")
    if tail != MCAP_MAGIC or size < 2 * len(MCAP_MAGIC):
        raise RecordingError(
            f"{path}: truncated recording (the writer did not finish; re-run this gait); "
            "`finbench extract --recover` reads what was written"
        )


def _decoded(messages: Iterable[tuple[Any, Any, Any]], col: _Collector) -> Iterator[tuple[str, Any, int]]:
    """(topic, decoded message or None when not needed, log time) with one cached decoder per channel."""
    factory = DecoderFactory()
    decoders: dict[int, Any] = {}
    for schema, channel, message in messages:
        topic = channel.topic
        if not col.needs_decoding(topic):
            yield topic, None, _wire_time(topic, message)
            continue
        decoder = decoders.get(channel.id)
        if decoder is None:
            decoder = decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            if decoder is None:
                raise ValueError(f"channel {topic} is {channel.message_encoding!r}, not finbench's protobuf")
        yield topic, decoder(message.data), _wire_time(topic, message)


def _wire_time(topic: str, message: Any) -> int:
    """The raw byte channels' host time: publish_time (format 2, whose log_time is device time; in format 1 both are
    the host's time); the other channels' log_time."""
    return message.publish_time if topic in WIRE_TOPICS else message.log_time


def _read_seeking(path: Path, col: _Collector, topics: list[str] | None, validate: bool,
                  attachments: bool) -> dict[str, str]:
    data = path.read_bytes()  # one read: the CRCs over the whole file, then the reader on the same bytes
    _check_magic(path, data)
    check_crcs(path, data)
    with io.BytesIO(data) as fh:
        reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            raise RecordingError(f"{path}: recording has no summary section; re-record the gait")
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        if METADATA_NAME not in meta:
            return {}  # not ours: read_recording says so, without decoding another tool's channels
        if attachments or validate:
            col.attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
        if validate or col.want_wire or topics is None or not _read_fast(path, memoryview(data), summary, col, topics):
            for topic, msg, log_time in _decoded(reader.iter_messages(topics=topics, log_time_order=False), col):
                col.add(topic, msg, log_time)
    if validate:
        if summary.statistics is None:
            raise RecordingError(f"{path}: no message statistics in the summary (the writer did not finish); "
                                 "re-run this gait")
        expected: dict[str, int] = {}  # per topic over its channels (a merged campaign file: one per gait)
        for cid, n in summary.statistics.channel_message_counts.items():
            topic = summary.channels[cid].topic
            expected[topic] = expected.get(topic, 0) + n
        if {k: v for k, v in expected.items() if v} != col.counts:
            raise RecordingError(f"{path}: message counts differ from the summary ({col.counts} vs {expected}); "
                                 "the file is damaged: re-run this gait")
    return meta.get(METADATA_NAME, {})


def _read_fast(path: Path, data: memoryview, summary: Any, col: _Collector, topics: list[str]) -> bool:
    """The extraction read through the chunks' message indexes (domain.recording.fast_read: sample blocks decoded
    with numpy, no per-message objects); False where that path does not apply (the mcap library reads instead)."""
    channels = [ch for ch in summary.channels.values() if ch.topic in topics]
    samples = [ch for ch in channels if ch.topic == "/fin/samples"]
    if len(samples) > 1:
        return False
    try:
        found = fast_read.indexed(data, summary, {ch.id for ch in channels})
        fast = fast_read.sample_blocks(found, summary, samples[0], SAMPLE_DTYPE) if samples else None
        side = fast_read.decode_each(found, summary, [ch for ch in channels if ch.topic != "/fin/samples"])
    except fast_read.NoFastPath:
        return False
    except fast_read.ChunkCRCError:
        raise _damaged(path, "chunk CRC mismatch") from None
    for topic, msg, log_time in side:
        col.add(topic, msg, log_time)
    if fast is not None and len(fast[2]):
        col.fast = fast
        col.counts["/fin/samples"] = len(fast[2])
    return True


def _fast_samples(scalars: dict[str, np.ndarray], raw: dict[str, np.ndarray], counts: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """_samples and _block_table from fast_read's arrays (the same values and dtypes)."""
    table = np.zeros(len(counts), BLOCK_DTYPE)
    table["first_index"], table["t0_us"] = scalars["first_index"], scalars["t0_us"]
    table["period_us"], table["count"] = scalars["period_us"], counts
    offset = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    index = np.repeat(table["first_index"], counts) + offset
    t_us = np.repeat(table["t0_us"].astype(np.float64), counts) + offset * np.repeat(
        table["period_us"].astype(np.float64), counts)
    values = {name: raw[name] for name in SAMPLE_FIELDS}  # of SAMPLE_DTYPE's types already
    if len(index) > 1 and not np.all(np.diff(index) >= 0):  # blocks out of order: as _samples, a stable sort
        order = np.argsort(index, kind="stable")
        index, t_us, values = index[order], t_us[order], {k: v[order] for k, v in values.items()}
    return index, t_us, values, table


def _read_recover(path: Path, col: _Collector, topics: list[str] | None) -> dict[str, str]:
    meta: dict[str, str] = {}
    with open(path, "rb") as fh:
        reader = NonSeekingReader(fh, decoder_factories=[DecoderFactory()])
        try:
            for record in reader.iter_metadata():
                if record.name == METADATA_NAME:
                    meta = dict(record.metadata)
        except Exception:  # noqa: BLE001 - a torn or damaged tail: the metadata read so far
            pass
    with open(path, "rb") as fh:
        reader = NonSeekingReader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
        try:
            for topic, msg, log_time in _decoded(reader.iter_messages(topics=topics, log_time_order=False), col):
                col.add(topic, msg, log_time)
        except Exception:  # noqa: BLE001 - the torn tail of a crashed writer (or a chunk failing its CRC)
            pass
    return meta


def _check_format(path: Path, meta: dict[str, str]) -> None:
    """Refuse a recording of a newer format than this reader knows (no key: version 1, the first format)."""
    text = meta.get("recording_format", "1")
    try:
        version = int(text)
    except ValueError:
        raise RecordingError(f"{path}: recording_format {text!r} is not a version number; the file is damaged: "
                             "re-run this gait") from None
    if version > FORMAT_VERSION:
        raise RecordingError(f"{path}: recording format {version} is newer than this finbench reads "
                             f"({FORMAT_VERSION}); upgrade finbench to read it")


def read_recording(path: str | Path, recover: bool = False, *, wire: bool = False, validate: bool = False,
                   attachments: bool = False, topics: Iterable[str] | None = None) -> Recording:
    """Read a recording; raise RecordingError (one line, naming file and fix) if it is unusable.

    topics: the channels to read (default: the extraction set, plus the raw byte channels with `wire`; every
    channel with `validate`). wire: keep every /raw/tx and /raw/rx chunk with its log time. validate: read every
    message and refuse a file whose counts differ from its summary (and read the attachments). attachments: read
    them (e.g. campaign.toml) without validating. recover: read a truncated file as far as its
    last complete chunk (for diagnosis only; no summary, so no validation).
    """
    path = Path(path)
    col = _Collector(wire)
    chosen: list[str] | None
    if validate:
        chosen = None
    elif topics is not None:
        chosen = list(topics) + (list(WIRE_TOPICS) if wire else [])
    else:
        chosen = list(TOPICS) + (list(WIRE_TOPICS) if wire else [])
    col.attachments = {}
    try:
        meta = (_read_recover(path, col, chosen) if recover
                else _read_seeking(path, col, chosen, validate, attachments))
    except RecordingError:
        raise
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such recording") from None
    except IsADirectoryError:
        raise RecordingError(f"{path}: a directory, not a recording (.mcap file)") from None
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read the recording ({exc.strerror})") from None
    except CRCValidationError as exc:
        raise _damaged(path, f"{type(exc.record).__name__.lower()} CRC mismatch") from None
    except Exception as exc:  # a damaged file: McapError, zstd, protobuf DecodeError, struct, Overflow, Unicode...
        detail = " ".join(str(exc).split())[:160]
        raise RecordingError(f"{path}: not a readable MCAP recording ({type(exc).__name__}: {detail}); "
                             "restore it from a backup or re-run this gait") from None
    if not meta:
        raise RecordingError(
            f"{path}: no '{METADATA_NAME}' metadata: not a finbench recording (made by another tool?)"
        )
    _check_format(path, meta)
    try:
        if col.fast is not None:
            index, t_us, raw, blocks = _fast_samples(*col.fast)
        else:
            index, t_us, raw = _samples(col.blocks)
            blocks = _block_table(col.blocks)
        gait = col.gait or json.loads(meta.get("gait", "{}"))
    except Exception as exc:  # a file whose CRCs were not computed (0) and whose content does not parse
        raise RecordingError(f"{path}: damaged recording content ({type(exc).__name__}); restore it from a backup "
                             "or re-run this gait") from None
    return Recording(path, meta, gait, index, t_us, raw, col.events, col.tare, col.truth, col.link, recover,
                     col.status, col.attachments, col.counts, col.messages, col.wire, blocks)
