"""Campaign recordings -> a dataset directory of Parquet tables (docs/architecture.md), and reading it back."""

from __future__ import annotations

import hashlib
import json
import os
from collections import Counter
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.extract import GaitRows, Settings, extract_gait
from analysis.quality import FLAG_NAMES
from domain.recording.reader import RecordingError, read_recording

FORMAT_VERSION = 1
TABLES = ("gaits", "cycles", "histories")
REQUIRED_GAIT_COLUMNS = (
    "material", "gait_id", "frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg",
    "stroke_pitch_offset_deg", "direction", "thrust_n", "power_w", "thrust_std_n", "power_std_w", "flags",
)


class DatasetError(ValueError):
    """A dataset cannot be written or read; the message names the path and the fix. The one definition: the forward
    models (analysis.models.data) raise it too, and callers that catch ValueError (the report's models) see it."""


@dataclass
class ExtractReport:
    """What an extraction did: gaits written, files skipped with their reasons, and flag counts."""

    gaits: int = 0
    samples: int = 0
    skipped: list[tuple[str, str]] = field(default_factory=list)
    flags: Counter[str] = field(default_factory=Counter)


def find_recordings(directories: Iterable[str | Path]) -> list[Path]:
    """Every finished recording (*.mcap, not hidden partial files) in the given campaign directories or files."""
    out: list[Path] = []
    for d in map(Path, directories):
        if d.is_file():
            out.append(d)
        elif d.is_dir():
            out += sorted(p for p in d.glob("*.mcap") if not p.name.startswith("."))
        else:
            raise DatasetError(f"{d}: no such campaign directory or recording")
    return out


def _one(args: tuple[str, Settings, bool]) -> tuple[str, GaitRows | None, str, int]:
    path, settings, recover = args
    try:
        rec = read_recording(path, recover=recover)
        return path, extract_gait(rec, settings), "", len(rec.index)
    except (RecordingError, ValueError, KeyError) as exc:
        return path, None, str(exc).splitlines()[0], 0


def extract_all(
    paths: list[Path],
    settings: Settings | None = None,
    workers: int | None = None,
    recover: bool = False,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[GaitRows], ExtractReport]:
    """Extract every recording, in parallel over processes; unusable files are reported and skipped."""
    settings = settings or Settings()
    report = ExtractReport()
    rows: list[GaitRows] = []
    jobs = [(str(p), settings, recover) for p in paths]
    workers = workers or min(len(jobs), os.cpu_count() or 1) or 1
    if workers == 1:
        results: Iterable = map(_one, jobs)
        pool = None
    else:
        pool = ProcessPoolExecutor(workers)
        results = pool.map(_one, jobs, chunksize=max(1, len(jobs) // (workers * 8)))
    try:
        for path, gait_rows, error, n_samples in results:
            if gait_rows is None:
                report.skipped.append((path, error))
            else:
                rows.append(gait_rows)
                report.gaits += 1
                report.samples += n_samples
                report.flags.update(f for f in gait_rows.gait["flags"].split(",") if f)
            if progress:
                progress(1)
    finally:
        if pool:
            pool.shutdown()
    return rows, report


def _sha256(path: Path) -> str:
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


def write_dataset(out: Path, rows: list[GaitRows], sources: list[Path], settings: Settings, version: str) -> None:
    """Write the three tables and meta.json into `out`, refusing to overwrite an existing dataset."""
    if out.exists() and any(out.iterdir()):
        raise DatasetError(f"{out}: already exists and is not empty; choose a new -o directory or remove it")
    if not rows:
        raise DatasetError("no usable recordings: nothing to write")
    tmp = out.with_name(f".{out.name}.partial")
    tmp.mkdir(parents=True, exist_ok=True)
    gaits = pd.DataFrame([r.gait for r in rows])
    cycles = pd.DataFrame([c for r in rows for c in r.cycles])
    hist = pd.concat([pd.DataFrame(r.histories) for r in rows], ignore_index=True)
    for name, df in (("gaits", gaits), ("cycles", cycles), ("histories", hist)):
        df.to_parquet(tmp / f"{name}.parquet", index=False)
    meta = {
        "format_version": FORMAT_VERSION,
        "software_version": version,
        "settings": {**asdict(settings), "thresholds": asdict(settings.thresholds)},
        "sources": {str(p): _sha256(p) for p in sources},
        "tables": {name: _sha256(tmp / f"{name}.parquet") for name in TABLES},
        "flags": list(FLAG_NAMES),
    }
    (tmp / "meta.json").write_text(json.dumps(meta, indent=1, default=str) + "\n")
    if out.exists():
        out.rmdir()
    tmp.rename(out)


def dataset_checksum(directory: str | Path) -> str:
    """One checksum of a dataset: the SHA-256 of its tables' checksums in meta.json."""
    meta = read_meta(directory)
    joined = "".join(f"{k}={v};" for k, v in sorted(meta["tables"].items()))
    return hashlib.sha256(joined.encode()).hexdigest()


def read_meta(directory: str | Path) -> dict:
    """meta.json of a dataset, checked for its format version."""
    path = Path(directory) / "meta.json"
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{directory}: not a dataset (no meta.json); make one with `finbench extract`") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: corrupt meta.json ({exc.msg}); re-run `finbench extract`") from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(
            f"{path}: dataset format {meta.get('format_version')!r}, this finbench reads {FORMAT_VERSION}; "
            "re-run `finbench extract`"
        )
    return meta


def read_table(directory: str | Path, name: str) -> pd.DataFrame:
    """One table of a dataset; gaits must have every required column."""
    read_meta(directory)
    path = Path(directory) / f"{name}.parquet"
    try:
        df = pd.read_parquet(path)
    except FileNotFoundError:
        raise DatasetError(f"{path}: missing table; re-run `finbench extract`") from None
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        raise DatasetError(f"{path}: unreadable Parquet ({type(exc).__name__}); re-run `finbench extract`") from None
    if name == "gaits":
        missing = [c for c in REQUIRED_GAIT_COLUMNS if c not in df.columns]
        if missing:
            raise DatasetError(f"{path}: missing columns {', '.join(missing)}; re-run `finbench extract`")
    return df


def summary(directory: str | Path) -> pd.DataFrame:
    """Per material: gait count, flagged count, thrust and power ranges, max figure of merit inputs."""
    g = read_table(directory, "gaits")
    grouped = g.groupby("material")
    out = pd.DataFrame({
        "gaits": grouped.size(),
        "backward": grouped["direction"].sum(),
        "flagged": grouped["flags"].apply(lambda s: int((s != "").sum())),
        "thrust_min_n": grouped["thrust_n"].min(),
        "thrust_max_n": grouped["thrust_n"].max(),
        "power_min_w": grouped["power_w"].min(),
        "power_max_w": grouped["power_w"].max(),
        "thrust_std_median_n": grouped["thrust_std_n"].median(),
    })
    return out.astype({"gaits": int, "backward": int, "flagged": int}).replace({np.nan: None})
