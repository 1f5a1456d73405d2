"""`finbench report DATASET [--models MODELS] -o REPORT_DIR`: the analyst's HTML and Markdown report."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import click

from analysis.cli_models import _family
from protocol.messages import LIMITS


def _gait_value(field: str, what: str, unit: str) -> Callable[[click.Context, click.Parameter, float], float]:
    """A --frequency / --offset check: a finite value inside the range a gait can have (the device's SET_GAIT limits,
    which bound every campaign grid and so every dataset)."""
    lo, hi = (float(x or 0) for x in LIMITS[("SET_GAIT", field)])

    def check(ctx: click.Context, param: click.Parameter, value: float) -> float:
        if not math.isfinite(value) or not lo <= value <= hi:
            raise click.BadParameter(f"{value:g} {unit} is not a {what} a gait can have; give a finite value in "
                                     f"{lo:g}..{hi:g} {unit} (the device's SET_GAIT limits)")
        return value

    return check


def _r_tip(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise click.BadParameter(f"{value:g}: the stroke axis to fin tip distance must be a finite length > 0 m; "
                                 "give it in metres (the default is 0.18125)")
    return value


@click.command()
@click.argument("dataset", type=click.Path(path_type=Path))
@click.option("--models", "models_dir", type=click.Path(path_type=Path), default=None,
              help="MODELS directory (finbench train): adds the forward-model table and model contours.")
@click.option("--family", default="lstm", show_default=True, callback=_family,
              help="Which model family draws the dense contours (with --models); falls back to any family present.")
@click.option("--grid", "grid_path", type=click.Path(exists=True, dir_okay=False, path_type=Path), default=None,
              help="A `finbench interpolate` GRID.parquet to contour instead of predicting the slices.")
@click.option("--frequency", "frequency_hz", default=2.0, show_default=True,
              callback=_gait_value("frequency_hz", "frequency", "Hz"), help="Frequency of the 3 x 3 grid (Hz).")
@click.option("--offset", "offset_deg", default=0.0, show_default=True,
              callback=_gait_value("stroke_pitch_offset_deg", "stroke-pitch offset", "deg"),
              help="Stroke-pitch offset of the 3 x 3 grid (deg).")
@click.option("--r-tip", "r_tip_m", type=float, default=None, callback=_r_tip,
              help="Stroke axis to fin tip (m) when the dataset carries no fin geometry [default 0.18125].")
@click.option("-o", "--out", "out_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="REPORT_DIR (must not exist or be empty).")
def report(dataset: Path, models_dir: Path | None, family: str, grid_path: Path | None, frequency_hz: float,
           offset_deg: float, r_tip_m: float | None, out_dir: Path) -> None:
    """Build the analyst's report from DATASET (and MODELS): contours, tables, computed conclusions."""
    from analysis.dataset import DatasetError
    from analysis.report.build import build_report
    from analysis.report.inputs import load_inputs

    t0 = time.perf_counter()
    if out_dir.exists() and (not out_dir.is_dir() or any(out_dir.iterdir())):
        raise click.ClickException(f"{out_dir}: exists and is not empty; choose a new -o directory or remove it")
    if grid_path is not None:  # before the dataset and the models are read: a wrong file costs no wait
        from analysis.report.grid import check_grid_file

        try:
            check_grid_file(grid_path)
        except ValueError as exc:
            raise click.ClickException(str(exc)) from None

    def step(what: str) -> None:
        click.echo(f"[{time.perf_counter() - t0:6.1f} s] {what}", err=True)

    step(f"reading {dataset}")
    try:
        inp = load_inputs(dataset, frequency_hz, offset_deg, r_tip_m)
    except DatasetError as exc:
        raise click.ClickException(str(exc)) from None
    if r_tip_m is not None and inp.r_tip_source.startswith("dataset") and inp.r_tip_m != r_tip_m:
        click.echo(f"warning: --r-tip {r_tip_m:g} ignored: the dataset's fin geometry says {inp.r_tip_m:g} m", err=True)
    step(f"{len(inp.gaits)} gaits, materials {', '.join(inp.materials)}; r_tip {inp.r_tip_m:g} m ({inp.r_tip_source})")
    if models_dir is not None:
        from analysis.report.models import attach_models

        step(f"models from {models_dir}")
        try:
            attach_models(inp, models_dir, family, grid_path, step)
        except (ValueError, OSError) as exc:  # ModelLoadError and the models' DatasetError are ValueErrors
            raise click.ClickException(str(exc).splitlines()[0]) from None
    try:
        out, found = build_report(inp, out_dir, step)
    except FileExistsError as exc:
        raise click.ClickException(str(exc)) from None
    for c in found:
        click.echo(f"- {c.sentence}")
    click.echo(f"wrote {out / 'report.html'}, {out / 'report.md'} and {len(list((out / 'figures').glob('*.png')))} "
               f"figures in {time.perf_counter() - t0:.1f} s")
