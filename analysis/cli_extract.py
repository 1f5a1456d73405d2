"""`finbench extract` (recordings -> dataset) and `finbench dataset show` (a dataset's summary table)."""

from __future__ import annotations

import time
from pathlib import Path

import click
from tqdm import tqdm

from analysis.cycles import parse_keep
from analysis.dataset import (
    DatasetError,
    extract_all,
    find_recordings,
    read_meta,
    repeatability,
    summary,
    verify_dataset,
    write_dataset,
)
from analysis.extract import Settings
from bench import __version__

#: phase bins per cycle at most: a cycle of the slowest gait (0.1 Hz) at the fastest sampling (2 kHz) has 20,000
#: samples, so more bins only interpolate; each bin is a row of histories.parquet per kept cycle (1e8 ran out of memory)
MAX_BINS = 20_000
REPEAT_ROWS = 20  #: repeated gaits listed by `dataset show` (the report has them all)


def _keep(ctx: click.Context, param: click.Parameter, value: str | None) -> tuple[int, int] | None:
    if value is None:
        return None
    try:
        return parse_keep(value)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


@click.command()
@click.argument("directories", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(path_type=Path), help="new dataset directory")
@click.option("--cycles", "keep", callback=_keep, help="steady cycles to keep, e.g. 4-8 (default: middle five)")
@click.option("--bins", type=click.IntRange(min=1, max=MAX_BINS), default=100, show_default=True,
              help="phase bins per cycle for time histories")
@click.option("--workers", type=click.IntRange(min=0), default=None,
              help="processes (default or 0: one per 250 files, at most one per core)")
@click.option("--recover", is_flag=True, help="read truncated recordings as far as they go (diagnosis only)")
@click.option("--strict", is_flag=True, help="exit non-zero if any recording was skipped")
def extract(directories: tuple[Path, ...], out: Path, keep: tuple[int, int] | None, bins: int,
            workers: int | None, recover: bool, strict: bool) -> None:
    """Extract every gait recording in DIRECTORIES (campaign dirs or .mcap files) into a dataset at OUT."""
    try:
        if out.exists() and any(out.iterdir()):
            raise DatasetError(f"{out}: already exists and is not empty; choose a new -o directory or remove it")
        paths = find_recordings(directories)
        if not paths:
            raise DatasetError(f"no recordings (*.mcap) in {', '.join(map(str, directories))}")
        settings = Settings(keep=keep, bins=bins)
        t0 = time.perf_counter()
        with tqdm(total=len(paths), unit="gait", desc="extract", dynamic_ncols=True) as bar:
            rows, report = extract_all(paths, settings, workers, recover, bar.update)
        elapsed = time.perf_counter() - t0
        for path, why in report.skipped:
            click.echo(f"skipped {why}" if path in why else f"skipped {path}: {why}", err=True)
        used = [p for p in paths if str(p) not in {s for s, _ in report.skipped}]
        write_dataset(out, rows, used, settings, __version__)
    except DatasetError as exc:
        raise click.ClickException(str(exc)) from None
    rate = report.samples / elapsed if elapsed > 0 else 0.0
    click.echo(f"{report.gaits} gaits, {report.samples} samples in {elapsed:.1f} s ({rate:,.0f} samples/s) -> {out}")
    if report.flags:
        click.echo("flags: " + ", ".join(f"{k} {v}" for k, v in report.flags.most_common()))
    else:
        click.echo("flags: none")
    meta = read_meta(out)
    runs, pooled = meta.get("runs", {}), meta.get("repeats", {}).get("gaits_pooled", 0)
    if len(runs) > 1:
        click.echo(f"runs: {len(runs)} ({'; '.join(runs)}); {pooled} gaits measured in more than one run, pooled as "
                   "more cycles of the same gait (gait_runs.parquet keeps each run; `finbench dataset show` "
                   "tabulates their repeatability)")
    if strict and report.skipped:
        raise click.ClickException(f"{len(report.skipped)} recording(s) skipped (--strict)")


@click.group()
def dataset() -> None:
    """Inspect a dataset made by `finbench extract`."""


@dataset.command("show")
@click.argument("directory", type=click.Path(path_type=Path))
def show(directory: Path) -> None:
    """Print a summary per material (gait counts, runs, flagged gaits, thrust and power ranges), then the
    repeatability of gaits measured in more than one run."""
    try:
        table = summary(directory)
        repeats = repeatability(directory)
    except DatasetError as exc:
        raise click.ClickException(str(exc)) from None
    problems = verify_dataset(directory)  # the tables the summary does not read are checked too
    if problems:
        for line in problems:
            click.echo(f"changed: {line}", err=True)
        raise click.ClickException(f"{len(problems)} table(s) of {directory} changed (listed above)")
    click.echo(table.to_string(float_format=lambda x: f"{x:.3f}"))
    click.echo("")
    if repeats.empty:
        click.echo("repeatability: every gait was measured in one run (extract several campaigns of a fin into "
                   "one dataset to compare runs)")
        return
    click.echo(f"repeatability of the {len(repeats)} gaits measured in more than one run (run sd: spread of the run "
               "means; cycle sd: cycle-to-cycle; ratio: run sd over what cycle noise alone gives the run means, "
               "about 1 when the runs agree):")
    shown = repeats.head(REPEAT_ROWS)
    click.echo(shown.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    if len(repeats) > len(shown):
        click.echo(f"... {len(repeats) - len(shown)} more (largest thrust ratios first); median thrust ratio "
                   f"{repeats.thrust_ratio.median():.2f}, power ratio {repeats.power_ratio.median():.2f}")
