"""One MCAP file per campaign (`finbench merge`): every gait file's messages, schemas, metadata records and
attachments in one file (Foxglove opens one file at a time), and reading it back as one Recording per gait.

Each input channel becomes a channel of its own, with the same topic and the channel metadata key `finbench_gait`
naming its gait, so tools that go by topic (Foxglove) see each topic once, on one timeline, while finbench splits
the file back into its gaits exactly. Identical schemas are stored once. A `finbench_merge` metadata record lists
the gaits in order with how many attachments each brought.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.reader import make_reader
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.decoder import DecoderFactory

from domain.recording import METADATA_NAME
from domain.recording.reader import (
    TOPICS,
    Recording,
    RecordingError,
    _block_table,
    _check_format,
    _Collector,
    _samples,
)

MERGE_METADATA = "finbench_merge"
GAIT_KEY = "finbench_gait"  #: the channel metadata key naming a merged channel's gait
CHUNK_SIZE = 1024 * 1024  #: larger chunks than a gait file's: the merged file is written in one go, not live


@dataclass(frozen=True)
class Merged:
    """What `merge` wrote: the file, its gaits and its message count."""

    path: Path
    gaits: list[str]
    messages: int


def merge(paths: list[Path], out: str | Path) -> Merged:
    """Write the recordings `paths` (in this order) into one MCAP file `out` (via a hidden partial name)."""
    out = Path(out)
    tmp = out.with_name(f".{out.name}.partial")
    gaits: list[str] = []
    attachments: list[int] = []
    count = 0
    try:
        with open(tmp, "wb") as oh:
            w = McapWriter(oh, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
            w.start(profile="", library="finbench merge")
            schema_ids: dict[tuple[str, str, bytes], int] = {}
            for path in paths:
                with open(path, "rb") as fh:
                    reader = make_reader(fh)
                    summary = reader.get_summary()
                    if summary is None:
                        raise RecordingError(f"{path}: recording has no summary section; re-record the gait")
                    metas = list(reader.iter_metadata())
                    ours = next((dict(m.metadata) for m in metas if m.name == METADATA_NAME), None)
                    if ours is None:
                        raise RecordingError(f"{path}: no '{METADATA_NAME}' metadata: not a finbench recording")
                    gait_id = ours.get("gait_id", path.stem)
                    gaits.append(gait_id)
                    for m in metas:
                        w.add_metadata(m.name, dict(m.metadata))
                    n = 0
                    for a in reader.iter_attachments():
                        w.add_attachment(a.create_time, a.log_time, a.name, a.media_type, bytes(a.data))
                        n += 1
                    attachments.append(n)
                    channels: dict[int, int] = {}
                    for cid, c in summary.channels.items():
                        s = summary.schemas[c.schema_id]
                        key = (s.name, s.encoding, bytes(s.data))
                        if key not in schema_ids:
                            schema_ids[key] = w.register_schema(s.name, s.encoding, bytes(s.data))
                        channels[cid] = w.register_channel(c.topic, c.message_encoding, schema_ids[key],
                                                           {**c.metadata, GAIT_KEY: gait_id})
                    for _, c, m in reader.iter_messages(log_time_order=False):
                        w.add_message(channels[c.id], m.log_time, m.data, m.publish_time, m.sequence)
                        count += 1
            w.add_metadata(MERGE_METADATA, {"gaits": json.dumps(gaits), "attachments": json.dumps(attachments),
                                            "files": json.dumps([p.name for p in paths])})
            w.finish()
            oh.flush()
            os.fsync(oh.fileno())
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return Merged(out, gaits, count)


def is_merged(path: str | Path) -> bool:
    """Whether an MCAP file is a merged campaign (its summary lists a finbench_merge metadata record).

    The summary section's bytes are looked at first: without the record's name in them the answer is no, without
    parsing the summary (extraction asks this of every gait file)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            if size >= 8 + 37:  # magic, footer (opcode, length, summary start, summary offset start, crc), magic
                fh.seek(size - 8 - 29 + 9)
                summary_start = int.from_bytes(fh.read(8), "little")
                if 0 < summary_start < size:
                    fh.seek(summary_start)
                    if MERGE_METADATA.encode() not in fh.read(size - summary_start):
                        return False
            fh.seek(0)
            summary = make_reader(fh).get_summary()
    except Exception:  # any file mcap cannot read is simply not a merged one (read_recording then says why)
        return False
    return summary is not None and any(m.name == MERGE_METADATA for m in summary.metadata_indexes)


def read_merged(path: str | Path, topics: tuple[str, ...] = TOPICS) -> list[Recording]:
    """Each gait of a merged campaign file as the Recording read_recording gives for its own file."""
    path = Path(path)
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        metas = list(reader.iter_metadata())
        index = next((dict(m.metadata) for m in metas if m.name == MERGE_METADATA), None)
        if summary is None or index is None:
            raise RecordingError(f"{path}: not a merged campaign file (no '{MERGE_METADATA}' metadata); make one "
                                 "with `finbench merge DIR -o FILE`")
        order = json.loads(index["gaits"])
        per_gait = {dict(m.metadata).get("gait_id"): dict(m.metadata) for m in metas if m.name == METADATA_NAME}
        counts = json.loads(index.get("attachments", "[]"))
        files = list(reader.iter_attachments())
        cols: dict[str, _Collector] = {g: _Collector(False) for g in order}
        start = 0
        for gait, n in zip(order, counts, strict=False):
            cols[gait].attachments = {a.name: bytes(a.data) for a in files[start:start + n]}
            start += n
        gait_of = {cid: c.metadata.get(GAIT_KEY, "") for cid, c in summary.channels.items()}
        factory = DecoderFactory()
        decoders: dict[int, Any] = {}
        for schema, channel, message in reader.iter_messages(topics=list(topics), log_time_order=False):
            decoder = decoders.get(channel.id)
            if decoder is None:
                decoder = decoders[channel.id] = factory.decoder_for(channel.message_encoding, schema)
            cols[gait_of[channel.id]].add(channel.topic, decoder(message.data), message.log_time)
    out = []
    for gait in order:
        col, meta = cols[gait], per_gait.get(gait, {})
        _check_format(path, meta)
        index_, t_us, raw = _samples(col.blocks)
        g = col.gait or json.loads(meta.get("gait", "{}"))
        out.append(Recording(path, meta, g, index_, t_us, raw, col.events, col.tare, col.truth, col.link, False,
                             col.status, col.attachments, col.counts, col.messages, col.wire, _block_table(col.blocks)))
    return out
