"""Campaign recordings -> a dataset directory of Parquet tables (docs/architecture.md), and reading it back.

Repeat runs: the recordings of one folder (one campaign directory) are one run, keyed "CAMPAIGN_ID DATE" (the date
its first gait was recorded) in a `run` column of every table. A gait measured in several runs of the same fin is
pooled in gaits.parquet (one row: means and cycle-to-cycle spreads over the used cycles of every run, so the noise
floor the models see includes run-to-run variation); gait_runs.parquet keeps one row per run, which the
repeatability table (run-to-run spread against cycle-to-cycle spread) is computed from. The same campaign given
twice (the same folder, or a copy of it) is refused.
"""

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

from analysis.extract import GaitRows, Settings, _means, extract_gait, retain_freed_memory
from analysis.quality import FLAG_NAMES
from bench import journal as jn
from bench.integrity import check_recording, missing_recordings
from domain.checksum import IntegrityError, sha256_of, verify_file
from domain.gait import GAIT_COLUMNS
from domain.recording.merge import is_merged, read_merged
from domain.recording.reader import RecordingError, read_recording

FORMAT_VERSION = 1
TABLES = ("gaits", "cycles", "histories", "gait_runs")
POOLED_RUN = "pooled"  #: the `run` of a mean history (cycle -1) pooled over several runs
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
    """Every finished recording (*.mcap, not hidden partial files) in the given campaign directories or files.
    The same campaign directory (or recording) given twice, under any spelling, is refused with one line."""
    directories = list(directories)
    _refuse_repeated(directories)
    out: list[Path] = []
    for d in map(Path, directories):
        if d.is_file():
            out.append(d)
        elif d.is_dir():
            found = sorted(p for p in d.glob("*.mcap") if not p.name.startswith("."))
            merged = [p for p in found if is_merged(p)]
            if merged and len(merged) < len(found):  # `finbench merge -o` into the folder: every gait twice
                raise DatasetError(f"{merged[0]} is a merged campaign file beside gait recordings in {d}: extracting "
                                   "both counts each gait twice; move it out of the folder, or extract it alone")
            _refuse_missing(d)
            out += found
        else:
            raise DatasetError(f"{d}: no such campaign directory or recording")
    return out


def _refuse_missing(directory: Path) -> None:
    """A campaign directory whose journal lists a gait done without its recording is refused (extracting the rest
    would quietly leave that gait out of the dataset), as `finbench status` and `merge` refuse it."""
    if not (directory / jn.JOURNAL_NAME).is_file():
        return  # a folder of recordings, not a campaign directory
    try:
        missing = missing_recordings(directory)
    except jn.JournalError:
        return  # an unreadable journal: each recording is then skipped naming it (check_recording)
    if missing:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise DatasetError(f"{missing[0]}{more}: {len(missing)} recording(s) journaled done are missing from "
                           f"{directory}; restore them from a backup of the campaign directory "
                           f"(`finbench status {directory}` lists them)")


def _refuse_repeated(directories: list[str | Path]) -> None:
    seen: dict[Path, str] = {}
    for d in directories:
        resolved = Path(d).resolve()
        if resolved in seen:
            raise DatasetError(f"{d} is given twice (the same campaign folder): give each campaign once")
        inside = [given for p, given in seen.items() if p in resolved.parents or resolved in p.parents]
        if inside:
            raise DatasetError(f"{d} and {inside[0]} are the same campaign (or one holds the other): give each "
                               "campaign once")
        seen[resolved] = str(d)


def _one(args: tuple[str, Settings, bool]) -> tuple[str, list[GaitRows] | None, str, int]:
    path, settings, recover = args
    try:
        if is_merged(path):  # `finbench merge`'s one file per campaign: every gait in it
            recs = read_merged(path)
        else:
            check_recording(path)  # a done gait of a campaign directory: its sha256 in the journal
            recs = [read_recording(path, recover=recover)]
        out = []
        for rec in recs:
            rows = extract_gait(rec, settings)
            rows.path = path
            out.append(rows)
        return path, out, "", sum(len(rec.index) for rec in recs)
    except (RecordingError, ValueError, KeyError) as exc:
        return path, None, str(exc).splitlines()[0], 0


#: files per extraction process by default: a pool pays its start-up and the pickling of every row back (~15 % more
#: CPU); measured (issue 22, tests/benchmarks/bench_ratios.py, the shared 2-core machine at load 8-11) 2 processes
#: took 1.3x as long as 1 for 192 gait files and 0.72x as long for the 864 of a paper-size campaign
FILES_PER_WORKER = 250


def default_workers(n_files: int) -> int:
    """The default extraction processes: one per FILES_PER_WORKER files, at most one per core, at least 1."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    return max(1, min(cores, n_files // FILES_PER_WORKER))


def extract_all(
    paths: list[Path],
    settings: Settings | None = None,
    workers: int | None = None,
    recover: bool = False,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[GaitRows], ExtractReport]:
    """Extract every recording, in parallel over processes; unusable files are reported and skipped."""
    settings = settings or Settings()
    retain_freed_memory()  # before the pool forks: the workers inherit it
    report = ExtractReport()
    rows: list[GaitRows] = []
    jobs = [(str(p), settings, recover) for p in paths]
    workers = workers or default_workers(len(jobs))
    if workers == 1:
        results: Iterable = map(_one, jobs)
        pool = None
    else:
        pool = ProcessPoolExecutor(workers)
        results = pool.map(_one, jobs, chunksize=max(1, len(jobs) // (workers * 8)))
    try:
        for path, file_rows, error, n_samples in results:
            if file_rows is None:
                report.skipped.append((path, error))
                continue
            report.samples += n_samples
            for gait_rows in file_rows:
                rows.append(gait_rows)
                report.gaits += 1
                report.flags.update(f for f in gait_rows.gait["flags"].split(",") if f)
            if progress:
                progress(1)
    finally:
        if pool:
            pool.shutdown()
    return rows, report


def assign_runs(rows: list[GaitRows]) -> dict[str, dict[str, object]]:
    """Key each row's run ("CAMPAIGN_ID DATE", the recordings of one folder and campaign id; " #2" where two runs
    would share a key) into its gait, cycle and history rows; refuse the same campaign given twice (a copy: the same
    gait recorded at the same moment in two folders). Returns the runs for meta.json."""
    groups: dict[tuple[str, str], list[GaitRows]] = {}
    for r in rows:
        folder = str(Path(r.path).resolve().parent) if r.path else ""
        groups.setdefault((folder, str(r.gait.get("campaign_id", ""))), []).append(r)
    runs: dict[str, dict[str, object]] = {}
    seen: dict[tuple[str, str, str], str] = {}
    for (folder, campaign_id), members in sorted(groups.items(), key=lambda kv: _first_time(kv[1]) + kv[0][0]):
        for r in members:
            stamp = str(r.gait.get("start_time", ""))
            fingerprint = (campaign_id, str(r.gait["gait_id"]), stamp)
            # a merged campaign file is named itself, not the folder it lies in
            where = str(Path(r.path)) if r.path and is_merged(Path(r.path)) else folder
            if stamp and fingerprint in seen and seen[fingerprint] != where:
                raise DatasetError(f"{seen[fingerprint]} and {where} hold the same campaign {campaign_id} (gait "
                                   f"{r.gait['gait_id']} recorded at {stamp} is in both): give it once")
            seen[fingerprint] = where
        date = _first_time(members)[:10] or "undated"
        key, n = f"{campaign_id} {date}", 2
        while key in runs:
            key, n = f"{campaign_id} {date} #{n}", n + 1
        runs[key] = {"campaign_id": campaign_id, "date": date, "source": folder, "gaits": len(members)}
        for r in members:
            r.gait["run"] = key
            for c in r.cycles:
                c["run"] = key
            r.histories["run"] = np.full(len(r.histories.get("cycle", [])), key, dtype=object)
    return runs


def _first_time(members: list[GaitRows]) -> str:
    stamps = sorted(str(r.gait.get("start_time", "")) for r in members if r.gait.get("start_time"))
    return stamps[0] if stamps else ""


def pool_runs(gait_runs: pd.DataFrame, cycles: pd.DataFrame, hist: pd.DataFrame,
              ) -> tuple[pd.DataFrame, pd.DataFrame, pd.DataFrame, pd.DataFrame, int]:
    """(gaits, gait_runs, cycles, histories, pooled): a gait of the same fin measured in several runs becomes one
    gaits row under the first run's gait_id (every table uses it; gait_runs keeps each run's own as
    `run_gait_id`): means and spreads over the used cycles of all its runs, cycles_used their sum, flags their union.
    Its mean history (cycle -1) is pooled the same way. Within one run two rows of the same gait stay apart."""
    gait_runs = gait_runs.copy()
    gait_runs["run_gait_id"] = gait_runs["gait_id"]
    if gait_runs.empty or gait_runs["run"].nunique() <= 1:
        gaits = gait_runs.drop(columns=["run_gait_id"]).assign(runs=1)
        return gaits, gait_runs, cycles, hist, 0
    params = [c for c in GAIT_COLUMNS if c in gait_runs]
    key = gait_runs[params].astype(float).round(6)
    key[["material", "fin_id", "run"]] = gait_runs[["material", "fin_id", "run"]]
    key["k"] = key.groupby(["run", "material", "fin_id", *params]).cumcount()
    group = key.groupby(["material", "fin_id", *params, "k"], sort=False).ngroup()
    canonical = gait_runs.groupby(group)["gait_id"].transform("first")
    rename = {(r, g): c for r, g, c in zip(gait_runs["run"], gait_runs["gait_id"], canonical, strict=True)}
    gait_runs["gait_id"] = canonical.to_numpy()
    cycles, hist = cycles.copy(), hist.copy()
    for df in (cycles, hist):
        df["gait_id"] = [rename.get((r, g), g) for r, g in zip(df["run"], df["gait_id"], strict=True)]
    rows, pooled = [], 0
    for _, members in gait_runs.groupby(group, sort=False):
        first = members.iloc[0].to_dict()
        first.pop("run_gait_id")
        first["runs"] = len(members)
        if len(members) > 1:
            pooled += 1
            first.update(_pooled_row(members, cycles))
        rows.append(first)
    gaits = pd.DataFrame(rows)
    multi = set(gaits.loc[gaits["runs"] > 1, "gait_id"])
    hist = _pooled_histories(hist, multi)
    return gaits, gait_runs, cycles, hist, pooled


def _pooled_row(members: pd.DataFrame, cycles: pd.DataFrame) -> dict[str, object]:
    gid = members["gait_id"].iloc[0]
    c = cycles[(cycles["gait_id"] == gid) & cycles["run"].isin(set(members["run"])) & cycles["used"]]
    out: dict[str, object] = dict(_means(c.to_dict("records")))
    out["cycles_used"] = int(len(c))
    flags = sorted({f for s in members["flags"] for f in str(s).split(",") if f})
    out["flags"] = ",".join(flags)
    out.update({f"flag_{name}": name in flags for name in FLAG_NAMES})
    for col in ("truth_thrust_n", "truth_power_w"):
        if col in members:
            out[col] = float(np.nanmean(members[col].to_numpy(float))) if members[col].notna().any() else np.nan
    out["run"] = "; ".join(members["run"])
    out["cycle_source"] = ",".join(sorted(set(map(str, members.get("cycle_source", [])))))
    return out


def _pooled_histories(hist: pd.DataFrame, multi: set[str]) -> pd.DataFrame:
    """Mean histories (cycle -1) of the gaits in `multi` recomputed over the used cycles of every run."""
    if not multi or hist.empty:
        return hist
    pooled_gait = hist["gait_id"].isin(multi)
    per_cycle = hist[pooled_gait & (hist["cycle"] >= 0)]
    means = per_cycle.groupby(["material", "gait_id", "bin"], as_index=False, sort=True).agg(
        campaign_id=("campaign_id", "first"), phase=("phase", "first"),
        **{k: (k, "mean") for k in ("stroke_deg", "pitch_deg", "thrust_n", "power_w")})
    means["cycle"], means["run"] = -1, POOLED_RUN
    keep = hist[~(pooled_gait & (hist["cycle"] == -1))]
    return pd.concat([keep, means[list(hist.columns)]], ignore_index=True)


def write_dataset(out: Path, rows: list[GaitRows], sources: list[Path], settings: Settings, version: str) -> None:
    """Write the four tables and meta.json into `out`, refusing to overwrite an existing dataset."""
    if out.exists() and any(out.iterdir()):
        raise DatasetError(f"{out}: already exists and is not empty; choose a new -o directory or remove it")
    if not rows:
        raise DatasetError("no usable recordings: nothing to write")
    runs = assign_runs(rows)
    gait_runs = pd.DataFrame([r.gait for r in rows])
    cycles = pd.DataFrame([c for r in rows for c in r.cycles])
    hist = pd.concat([pd.DataFrame(r.histories) for r in rows], ignore_index=True)
    gaits, gait_runs, cycles, hist, pooled = pool_runs(gait_runs, cycles, hist)
    tmp = out.with_name(f".{out.name}.{os.getpid()}.partial")  # unique per process: two extracts never share it
    try:
        tmp.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DatasetError(f"{out}: cannot write the dataset there ({exc.strerror}); choose a writable -o "
                           "directory") from None
    for name, df in (("gaits", gaits), ("cycles", cycles), ("histories", hist), ("gait_runs", gait_runs)):
        df.to_parquet(tmp / f"{name}.parquet", index=False)
    meta = {
        "format_version": FORMAT_VERSION,
        "software_version": version,
        "settings": {**asdict(settings), "thresholds": asdict(settings.thresholds)},
        "sources": {str(p): sha256_of(p) for p in sources},
        "tables": {name: sha256_of(tmp / f"{name}.parquet") for name in TABLES},
        "flags": list(FLAG_NAMES),
        "runs": runs,
        "repeats": {"gaits_pooled": pooled, "how": "a gait measured in several runs of one fin is one gaits row: "
                                                  "means and spreads over the used cycles of every run"},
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
    """meta.json of a dataset, checked for its format version and shape (a `tables` map of checksums)."""
    path = Path(directory) / "meta.json"
    try:
        meta = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise DatasetError(f"{directory}: not a dataset (no meta.json); make one with `finbench extract`") from None
    except (IsADirectoryError, NotADirectoryError):
        raise DatasetError(f"{directory}: not a dataset directory; make one with `finbench extract`") from None
    except OSError as exc:
        raise DatasetError(f"{path}: cannot read meta.json ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(f"{path}: corrupt meta.json ({exc.msg}); re-run `finbench extract`") from None
    except UnicodeDecodeError:
        raise DatasetError(f"{path}: corrupt meta.json (not UTF-8 text); re-run `finbench extract`") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("tables", {}), dict):
        raise DatasetError(f"{path}: corrupt meta.json (not a dataset's meta object); re-run `finbench extract`")
    if meta.get("format_version") != FORMAT_VERSION:
        raise DatasetError(
            f"{path}: dataset format {meta.get('format_version')!r}, this finbench reads {FORMAT_VERSION}; "
            "re-run `finbench extract`"
        )
    return meta


def verify_table(directory: str | Path, name: str, meta: dict | None = None) -> Path:
    """The path of table `name`, after checking it against its sha256 in meta.json (DatasetError naming the file
    otherwise: missing, changed, or no checksum recorded). Every dataset reader calls this before it reads."""
    meta = read_meta(directory) if meta is None else meta
    path = Path(directory) / f"{name}.parquet"
    if not path.exists():
        raise DatasetError(f"{path}: missing table; re-run `finbench extract`")
    try:
        verify_file(path, meta.get("tables", {}).get(name), "the dataset's meta.json",
                    "the table was altered or damaged: restore the dataset from a backup or re-run `finbench extract`")
    except IntegrityError as exc:
        raise DatasetError(str(exc)) from None
    return path


def verify_dataset(directory: str | Path) -> list[str]:
    """Every problem of a dataset directory, one line each (a changed, missing or unlisted table); [] when intact."""
    try:
        meta = read_meta(directory)
    except DatasetError as exc:
        return [str(exc)]
    problems = []
    names = set(meta.get("tables", {})) | {p.stem for p in Path(directory).glob("*.parquet")}
    for name in sorted(names):
        try:
            verify_table(directory, name, meta)
        except DatasetError as exc:
            problems.append(str(exc))
    return problems


def read_table(directory: str | Path, name: str) -> pd.DataFrame:
    """One table of a dataset, checked against its sha256 in meta.json; gaits must have every required column."""
    path = verify_table(directory, name)
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        raise DatasetError(f"{path}: unreadable Parquet ({type(exc).__name__}); re-run `finbench extract`") from None
    if name == "gaits":
        missing = [c for c in REQUIRED_GAIT_COLUMNS if c not in df.columns]
        if missing:
            raise DatasetError(f"{path}: missing columns {', '.join(missing)}; re-run `finbench extract`")
    return df


#: value -> its cycle-to-cycle spread column in gait_runs (the repeatability table's two quantities)
REPEAT_VALUES = {"thrust_n": "thrust_std_n", "power_w": "power_std_w"}


def repeatability(directory: str | Path) -> pd.DataFrame:
    """Per gait measured in two runs or more (gait_runs.parquet): for thrust and power, the run-to-run spread (sd
    of the run means), the cycle-to-cycle spread (pooled within-run sd), and their ratio to what cycle noise alone
    would give the run means (cycle sd / sqrt(cycles per run)): about 1 when runs agree within the noise, well
    above 1 when the fin or bench changed between runs. Empty for a dataset of one run (or made before runs)."""
    path = Path(directory) / "gait_runs.parquet"
    meta = read_meta(directory)
    if not path.exists() and "gait_runs" not in meta.get("tables", {}):
        return pd.DataFrame()
    verify_table(directory, "gait_runs", meta)
    try:
        g = pd.read_parquet(path)
    except Exception as exc:  # pyarrow raises several kinds for a damaged file
        raise DatasetError(f"{path}: unreadable Parquet ({type(exc).__name__}); re-run `finbench extract`") from None
    if "run" not in g or g.empty:
        return pd.DataFrame()
    rows = []
    for (material, gait_id), m in g.groupby(["material", "gait_id"], sort=True):
        if m["run"].nunique() < 2:
            continue
        row: dict[str, object] = {"material": material, "gait_id": gait_id, "runs": int(m["run"].nunique()),
                                  "cycles": int(m["cycles_used"].sum())}
        n = max(float(m["cycles_used"].mean()), 1.0)
        for value, spread in REPEAT_VALUES.items():
            name = value.rsplit("_", 1)[0]
            unit = value.rsplit("_", 1)[1]
            run_sd = float(m[value].std(ddof=1))
            cycle_sd = float(np.sqrt(np.nanmean(m[spread].to_numpy(float) ** 2)))
            row[f"{name}_run_sd_{unit}"] = run_sd
            row[f"{name}_cycle_sd_{unit}"] = cycle_sd
            row[f"{name}_ratio"] = run_sd / (cycle_sd / np.sqrt(n)) if cycle_sd > 0 else np.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    if out.empty:
        return out
    return out.sort_values(["material", "thrust_ratio"], ascending=[True, False]).reset_index(drop=True)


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
        "runs": grouped["run"].apply(lambda s: len({r for v in s for r in str(v).split("; ") if r}))
        if "run" in g else 1,
    })
    return out.astype({"gaits": int, "backward": int, "flagged": int, "runs": int}).replace({np.nan: None})
