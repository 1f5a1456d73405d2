"""Single-bit flips in a file on disk, each judged: detected with one line, or every decoded value identical.

Shared by the bounded property test of the normal suite (tests/analysis/test_bitflips.py) and the full 1,000-flip run of
`make reliability` (tests/reliability/test_integrity.py). A flip is "silent" when the file is accepted with changed
content, a "traceback" when the reader raises anything but its own one-line error.
"""

from __future__ import annotations

import random
import shutil
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd


@dataclass
class FlipResult:
    """What the flips in one file gave."""

    target: str
    flips: int = 0
    detected: int = 0
    identical: int = 0
    silent: list[str] = field(default_factory=list)
    tracebacks: list[str] = field(default_factory=list)
    multiline: list[str] = field(default_factory=list)

    def row(self) -> dict[str, Any]:
        return {"target": self.target, "flips": self.flips, "detected": self.detected, "identical": self.identical,
                "silent": len(self.silent), "tracebacks": len(self.tracebacks)}


def flip_file(path: Path, read: Callable[[Path], Any], same: Callable[[Any, Any], bool],
              expected: type[BaseException] | tuple[type[BaseException], ...], flips: int, seed: int,
              target: str) -> FlipResult:
    """Flip `flips` random single bits of `path` (seeded), one at a time on the original bytes; after each, `read`
    must raise `expected` with a one-line message, or return content `same` as the original's. Restores the file."""
    original = path.read_bytes()
    backup = path.with_name(path.name + ".orig")
    shutil.copyfile(path, backup)
    base = read(path)
    rng = random.Random(seed)
    out = FlipResult(target)
    try:
        for _ in range(flips):
            pos, bit = rng.randrange(len(original)), rng.randrange(8)
            data = bytearray(original)
            data[pos] ^= 1 << bit
            path.write_bytes(data)
            out.flips += 1
            try:
                content = read(path)
            except expected as exc:
                out.detected += 1
                if "\n" in str(exc).strip() or not str(exc).strip():
                    out.multiline.append(f"byte {pos} bit {bit}: {exc!r}")
                continue
            except Exception as exc:  # noqa: BLE001 - what the test counts: a traceback the user would see
                out.tracebacks.append(f"byte {pos} bit {bit}: {type(exc).__name__}: {exc}")
                continue
            if same(base, content):
                out.identical += 1
            else:
                out.silent.append(f"byte {pos} bit {bit}")
    finally:
        shutil.copyfile(backup, path)
        backup.unlink()
    return out


def recording_content(path: Path) -> tuple[Any, ...]:
    """Every decoded value of a recording: metadata, gait, samples, side channels, attachments, wire bytes."""
    from domain.recording.reader import read_recording

    r = read_recording(path, validate=True, wire=True)
    return (r.metadata, r.gait, r.index.tobytes(), r.t_us.tobytes(), {k: v.tobytes() for k, v in r.raw.items()},
            r.events, r.tare, r.truth, r.link, r.status, r.attachments, r.message_counts, r.wire, r.blocks.tobytes())


def frames_same(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Same columns, dtypes and values (NaN equal to NaN, bit for bit for floats)."""
    if list(a.columns) != list(b.columns) or list(a.dtypes) != list(b.dtypes) or a.shape != b.shape:
        return False
    for c in a.columns:
        x, y = a[c].to_numpy(), b[c].to_numpy()
        if x.dtype.kind in "fiub":
            if x.tobytes() != y.tobytes():
                return False
        elif not all(u == v or (u != u and v != v) for u, v in zip(x, y, strict=True)):
            return False
    return True


def state_same(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Two model state dicts hold the same tensors, byte for byte."""
    return a.keys() == b.keys() and all(np.array_equal(a[k].numpy().view(np.uint8), b[k].numpy().view(np.uint8))
                                        for k in a)
