"""Compatibility wrapper: the bench's view of a recording (validated read) over analysis.recordings, the one reader."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from analysis.recordings import RecordingError, read_recording

__all__ = ["Recording", "RecordingError", "read"]


@dataclass
class Recording:
    """What a recording holds, decoded with the schemas stored in the file."""

    path: Path
    metadata: dict[str, str]
    attachments: dict[str, bytes]
    message_counts: dict[str, int]
    samples: np.ndarray  #: SAMPLE_DTYPE rows, in index order
    sample_index: np.ndarray  #: device sample index of each row (uint64)
    messages: dict[str, list[Any]] = field(default_factory=dict)  #: topic -> decoded messages (not samples/raw)
    raw: dict[str, bytes] = field(default_factory=dict)  #: "tx"/"rx" -> the byte stream

    def meta_json(self, key: str) -> Any:
        """A structured metadata value (stored as JSON)."""
        return json.loads(self.metadata[key])


def read(path: str | Path, *, with_raw: bool = True) -> Recording:
    """Read a recording end to end, checked against its summary; RecordingError if incomplete or damaged."""
    rec = read_recording(path, wire=with_raw, validate=True)
    return Recording(
        path=rec.path,
        metadata=rec.metadata,
        attachments=rec.attachments,
        message_counts=rec.message_counts,
        samples=rec.sample_rows(),
        sample_index=rec.index.astype(np.uint64),
        messages=rec.messages,
        raw={d: rec.wire_bytes(d) for d in ("tx", "rx")} if with_raw else {},
    )
