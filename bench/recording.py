"""Reads a per-gait MCAP recording back: validity check, metadata, attachments and decoded channels."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from bench.recorder import METADATA_NAME
from protocol.messages import SAMPLE_DTYPE


class RecordingError(ValueError):
    """A file is not a complete, readable finbench recording; the message names the file and the fix."""


@dataclass
class Recording:
    """What a recording holds, decoded with the schemas stored in the file."""

    path: Path
    metadata: dict[str, str]
    attachments: dict[str, bytes]
    message_counts: dict[str, int]
    samples: np.ndarray  #: SAMPLE_DTYPE rows, in order
    sample_index: np.ndarray  #: device sample index of each row (uint64)
    messages: dict[str, list[Any]] = field(default_factory=dict)  #: topic -> decoded messages (not samples/raw)
    raw: dict[str, bytes] = field(default_factory=dict)  #: "tx"/"rx" -> the byte stream

    def meta_json(self, key: str) -> Any:
        """A structured metadata value (stored as JSON)."""
        return json.loads(self.metadata[key])


def read(path: str | Path, *, with_raw: bool = True) -> Recording:
    """Read a recording end to end through its summary; raise RecordingError if it is incomplete or damaged."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise RecordingError(f"{path}: no MCAP summary (the writer did not finish); re-run this gait")
            metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            if METADATA_NAME not in metadata:
                raise RecordingError(f"{path}: no '{METADATA_NAME}' metadata record; not a finbench recording")
            attachments = {a.name: bytes(a.data) for a in reader.iter_attachments()}
            counts: dict[str, int] = {}
            blocks: list[np.ndarray] = []
            index: list[np.ndarray] = []
            messages: dict[str, list[Any]] = {}
            raw: dict[str, list[bytes]] = {"tx": [], "rx": []}
            for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=False):
                topic = channel.topic
                counts[topic] = counts.get(topic, 0) + 1
                if topic == "/fin/samples":
                    rows = np.zeros(decoded.count, SAMPLE_DTYPE)
                    for name in SAMPLE_DTYPE.names:
                        rows[name] = getattr(decoded, name)
                    blocks.append(rows)
                    index.append(decoded.first_index + np.arange(decoded.count, dtype=np.uint64))
                elif topic.startswith("/raw/"):
                    if with_raw:
                        raw[topic[5:]].append(decoded.data)
                else:
                    messages.setdefault(topic, []).append(decoded)
    except (McapError, OSError, EOFError, ValueError) as exc:
        if isinstance(exc, RecordingError):
            raise
        problem = f"{type(exc).__name__}: {exc}"
        raise RecordingError(f"{path}: incomplete or damaged MCAP ({problem}); re-run this gait") from exc
    expected = {summary.channels[cid].topic: n for cid, n in summary.statistics.channel_message_counts.items()}
    if {k: v for k, v in expected.items() if v} != counts:
        raise RecordingError(f"{path}: message counts differ from the summary ({counts} vs {expected})")
    return Recording(
        path=path,
        metadata=metadata[METADATA_NAME],
        attachments=attachments,
        message_counts=counts,
        samples=np.concatenate(blocks) if blocks else np.zeros(0, SAMPLE_DTYPE),
        sample_index=np.concatenate(index) if index else np.zeros(0, np.uint64),
        messages=messages,
        raw={k: b"".join(v) for k, v in raw.items()},
    )
