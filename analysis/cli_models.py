"""`finbench train`, `finbench evaluate` and `finbench interpolate`: the forward models from the command line."""

from __future__ import annotations

import math
import time
from pathlib import Path

import click

from analysis.models.families import UnknownFamilyError, family_names, get_family
from domain.tables import GRID_POINTS, PAPER_GRID_COUNT

DIRECTIONS = {"forward": (0,), "backward": (1,), "both": (0, 1)}
#: --threads at most (train, evaluate, interpolate, inverse, closed-loop): torch's set_num_threads segfaulted at 1e8
#: (interpolate exit 139) and a number past a C long was 'Overflow when unpacking long'; 256 ran fine on 2 cores
MAX_THREADS = 256
THREADS = click.IntRange(min=1, max=MAX_THREADS)


def _fail(exc: Exception) -> click.ClickException:
    return click.ClickException(str(exc))


def _checked(names: tuple[str, ...]) -> tuple[str, ...]:
    """`names` if every one has a registry row; else the registry's one-line refusal naming the known families."""
    try:
        for name in names:
            get_family(name)
    except UnknownFamilyError as exc:
        raise click.BadParameter(str(exc)) from None
    return names


def _finite(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    """FloatRange lets nan through (every comparison with it is false); a nan share was numpy's traceback."""
    if value is not None and not math.isfinite(value):
        raise click.BadParameter(f"{value} is not a number; give a share in 0.01..0.9")
    return value


def _family_list(ctx: click.Context, param: click.Parameter, value: str) -> tuple[str, ...]:
    """--family for train: 'all' (every registered family, in registry order) or a comma-separated list."""
    return family_names() if value == "all" else _checked(tuple(f.strip() for f in value.split(",")))


def _family(ctx: click.Context, param: click.Parameter, value: str | tuple[str, ...]) -> str | tuple[str, ...]:
    """--family for evaluate (several) and interpolate (one): registered families, or their ensembles' names
    (FAMILY-ensN)."""
    from analysis.models.ensemble import parse_name

    _checked(tuple(parse_name(v)[0] for v in (value if isinstance(value, tuple) else (value,))))
    return value


@click.command()
@click.argument("dataset", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--material", "-m", multiple=True, help="Material(s) to train (default: every material in DATASET).")
@click.option("--family", "-f", "families", default="all", show_default=True, callback=_family_list,
              help=f"{' | '.join(family_names())} | all (comma-separated list allowed).")
@click.option("-o", "--out", "models_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="MODELS directory (MATERIAL/FAMILY.pt + .json are written there).")
@click.option("--seed", type=click.IntRange(min=0, max=2**63 - 1), default=0, show_default=True,
              help="Training seed (same seed, same weights).")
@click.option("--max-epochs", type=click.IntRange(min=1), default=None, help="Cap on epochs (default: per family).")
@click.option("--patience", type=click.IntRange(min=0), default=150, show_default=True,
              help="Early-stopping patience in epochs.")
@click.option("--threads", type=THREADS, default=1, show_default=True, help="torch intra-op threads.")
@click.option("--device", default="auto", show_default=True, type=click.Choice(["auto", "cpu", "cuda"]),
              help="auto: a CUDA GPU when present, else CPU.")
@click.option("--holdout/--no-holdout", default=True, show_default=True,
              help="Exclude the paper's holdout (1.25 Hz, offset 0, amplitude 25 deg) from training.")
@click.option("--ensemble", type=click.IntRange(min=0), default=0, show_default=True,
              help="Train N members of each (neural) family, seeds SEED..SEED+N-1, saved as FAMILY-ensN "
                   "(0: single models).")
@click.option("--calibration", "calibration_split", type=click.Choice(["holdout", "planes", "random", "none"]),
              default="holdout", show_default=True,
              help="How the 90 % prediction intervals are calibrated: holdout = a seeded part of the paper's holdout "
                   "gaits (a gait and its backward twin together), never trained on, the rest of the holdout "
                   "evaluates them (falls back to planes without a holdout); planes = leave-one-plane-out folds of "
                   "the training gaits (one more fit per fold); random = a random calibration split kept out of "
                   "training; none = no intervals.")
@click.option("--calibration-fraction", type=click.FloatRange(0.01, 0.9), default=None, callback=_finite,
              help="The calibration share: of the holdout's gaits with --calibration holdout (default 0.5), of the "
                   "non-holdout gaits with --calibration random (default 0.15, at most 0.5).")
@click.option("--force", is_flag=True, help="Replace models already in MODELS.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bars.")
def train(dataset: Path, material: tuple[str, ...], families: tuple[str, ...], models_dir: Path, seed: int,
          max_epochs: int | None, patience: int, threads: int, device: str, holdout: bool, ensemble: int,
          calibration_fraction: float | None, calibration_split: str, force: bool, quiet: bool) -> None:
    """Train forward models (gait -> thrust, power) on DATASET for each material and family."""

    from analysis.dataset import DatasetError
    from analysis.models.artifacts import model_paths, save_model
    from analysis.models.data import dataset_materials, load_material
    from analysis.models.ensemble import ensemble_name
    from analysis.models.training import (
        TrainingDataError,
        TrainSettings,
        calibration_shortfall,
        check_trainable,
        resolve_calibration,
        train_ensemble,
    )
    from analysis.models.training import train as train_one
    from analysis.models.validity import SHORT

    if calibration_split == "random" and calibration_fraction is not None and calibration_fraction > 0.5:
        raise click.BadParameter(f"{calibration_fraction:g}: with --calibration random at most 0.5 (the rest trains)",
                                 param_hint="--calibration-fraction")
    if ensemble == 1:
        raise click.BadParameter("an ensemble needs at least 2 members (0: single models)", param_hint="--ensemble")
    _check_models_out(models_dir)
    if ensemble:
        closed = [f for f in families if get_family(f).closed_form]
        if closed and len(closed) == len(families):
            raise click.BadParameter(f"{', '.join(closed)}: fitted in closed form, every member would be the same; "
                                     f"ensembles take neural families", param_hint="--ensemble")

    try:
        materials = material or dataset_materials(dataset)
        datas = {m: load_material(dataset, m) for m in materials}
    except (DatasetError, OSError) as exc:
        raise _fail(exc) from None
    # with --ensemble, closed-form families (identical members) train as single models
    names = {f: ensemble_name(f, ensemble if ensemble and not get_family(f).closed_form else None) for f in families}
    existing = [p for m in materials for f in families for p in model_paths(models_dir, m, names[f]) if p.exists()]
    if existing and not force:
        raise click.ClickException(f"{existing[0]}: a model is already there (and {len(existing) - 1} more files); "
                                   f"pass --force to replace, or choose another -o")
    settings = TrainSettings(seed=seed, max_epochs=max_epochs, patience=patience, threads=threads, device=device,
                             holdout=holdout, cal_fraction=calibration_fraction, cal_scheme=calibration_split)
    resolved = {m: resolve_calibration(datas[m], settings.resolved(families[0])) for m in materials}
    short = {}
    try:  # every material checked before any model is trained: a refusal leaves nothing behind
        for m in materials:
            check_trainable(datas[m], resolved[m][1], resolved[m][0])
            short[m] = calibration_shortfall(datas[m], resolved[m][0], resolved[m][1])
    except TrainingDataError as exc:
        raise _fail(exc) from None
    for m in materials:
        _, why, fix = short[m]
        if why and calibration_split in ("random", "planes"):  # asked for by name: refused, not silently dropped
            raise click.ClickException(f"{m}: --calibration {calibration_split}: {why}; {fix}, or pass "
                                       "--calibration none to train without intervals")
    for m in materials:
        data = datas[m]
        used, split, fallback = resolved[m]
        counts = split.counts()
        if fallback:
            click.echo(f"{m}: {fallback}")
        if short[m][1]:  # the default scheme: the models are saved without intervals, their cards say why
            click.echo(f"{m}: no prediction intervals: {short[m][1]}; {short[m][2]}")
        if used.cal_scheme == "planes":
            folds = data.plane_folds(split, settings.split_seed)
            cal = (f"calibration: {len(folds)} leave-one-plane-out folds ("
                   f"{', '.join(f'{SHORT[c]} {v:g}' for (c, v), _ in folds)}), "
                   f"{sum(int(k.sum()) for _, k in folds)} gaits")
        elif used.cal_scheme == "holdout":
            cal = (f"calibration {counts['cal']} of the holdout's gaits (twins together), "
                   f"{int(split.evaluation.sum())} left to evaluate the intervals")
        else:
            cal = f"calibration {counts['cal']} ({used.cal_scheme})"
        click.echo(f"{m}: {len(data.gaits)} gaits; holdout {counts['holdout']}, train {counts['train']}, "
                   f"validation {counts['val']}, {cal}, test {counts['test']}")
        for f in families:
            t0 = time.perf_counter()
            try:
                if names[f] != f:
                    model, report = train_ensemble(data, f, ensemble, settings, progress=not quiet)
                else:
                    model, report = train_one(data, f, settings, progress=not quiet)
                card = save_model(model, data, report, models_dir, overwrite=force)
            except (DatasetError, FileExistsError) as exc:
                raise _fail(exc) from None
            tm, hm = report["metrics"]["test"], report["metrics"]["holdout"]
            click.echo(f"  {names[f]:8s} MAE test ({counts['test']} gaits) {tm['thrust_mae_n']:.4f} N "
                       f"{tm['power_mae_w']:.4f} W | holdout ({counts['holdout']}) {hm['thrust_mae_n']:.4f} N "
                       f"{hm['power_mae_w']:.4f} W | {time.perf_counter() - t0:6.1f} s -> {card}")


def _check_models_out(models_dir: Path) -> None:
    """-o must be a new or empty directory or a MODELS folder (model cards), and writable: checked before training,
    so nothing is mixed into a campaign, a dataset or another folder (issue 20)."""
    from analysis.cli_verify import kind_of

    if models_dir.exists() and not models_dir.is_dir():
        raise click.ClickException(f"{models_dir}: a file, not a MODELS directory; choose another -o")
    if models_dir.is_dir() and any(models_dir.iterdir()) and kind_of(models_dir) != "models":
        raise click.ClickException(f"{models_dir}: not empty and not a MODELS folder (no model cards); choose a new "
                                   "or empty -o directory")
    if models_dir.exists():
        return
    top = models_dir
    while not top.parent.exists() and top.parent != top:
        top = top.parent
    try:  # a probe: made and removed again, so a refusal later (a bad dataset) leaves nothing behind
        models_dir.mkdir(parents=True)
        for d in [models_dir, *models_dir.parents]:
            d.rmdir()
            if d == top:
                break
    except OSError as exc:
        raise click.ClickException(f"{models_dir}: cannot create the MODELS directory ({exc.strerror}); choose a "
                                   "writable -o") from None


@click.command()
@click.argument("models_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("dataset", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where evaluation.md and evaluation.csv go (default: MODELS).")
@click.option("--family", "-f", multiple=True, callback=_family,
              help=f"Only these families or model names (default: all found): {', '.join(family_names())}, "
                   f"FAMILY-ensN.")
@click.option("--threads", type=THREADS, default=1, show_default=True, help="torch intra-op threads.")
@click.option("--force", is_flag=True, help="Replace an evaluation already in the output directory.")
def evaluate(models_dir: Path, dataset: Path, out_dir: Path | None, family: tuple[str, ...], threads: int,
             force: bool) -> None:
    """The paper's model table for every model in MODELS on DATASET: test split and holdout, against the noise,
    with the calibrated 90 % intervals' coverage, width and spread-vs-error rank correlation."""
    from analysis.dataset import DatasetError
    from analysis.models.artifacts import ModelLoadError
    from analysis.models.evaluate import coverage_table, ranking, to_markdown, to_text
    from analysis.models.evaluate import evaluate as run_evaluation
    from analysis.models.training import torch_threads

    out_dir = out_dir or models_dir
    _check_evaluation_out(out_dir, force)
    try:
        with torch_threads(threads):
            table = run_evaluation(models_dir, dataset, time.perf_counter, family or None)
    except (ModelLoadError, DatasetError) as exc:
        raise _fail(exc) from None
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise click.ClickException(f"{out_dir}: cannot create the output directory ({exc.strerror}); choose a "
                                   "writable -o") from None
    click.echo(to_text(table.drop(columns=["thrust_cover90", "power_cover90", "thrust_width90_n", "power_width90_w",
                                           "thrust_spearman", "power_spearman"])))
    click.echo("noise = mean cycle-to-cycle std over the used cycles; *_vs_noise = error / noise; "
               "*_truth = error against the simulator's noise-free truth (where the dataset has it)")
    cov = coverage_table(table)
    if len(cov):
        click.echo("\n90 % prediction intervals (conformal; docs/models.md): coverage, mean width, "
                   "spread-vs-error Spearman (ensembles)")
        click.echo(to_text(cov))
    else:
        why = table.attrs.get("no_intervals") or {}
        click.echo("no model with prediction intervals" + (":" if why else ""))
        for name, reason in why.items():
            click.echo(f"  {name}: {reason}")
    for split in ("test", "holdout"):
        click.echo(f"ranking by thrust error ({split}): {' < '.join(ranking(table, split))}")
    (out_dir / "evaluation.md").write_text(to_markdown(table))
    table.to_csv(out_dir / "evaluation.csv", index=False)
    from analysis.report import eval_inputs

    eval_inputs.write(out_dir, eval_inputs.fingerprint(models_dir, dataset, family or None))  # the report checks it
    click.echo(f"wrote {out_dir / 'evaluation.md'} and {out_dir / 'evaluation.csv'}")


#: what `finbench evaluate` writes into its output directory
EVALUATION_FILES = ("evaluation.md", "evaluation.csv", "evaluation.inputs.json")


def _check_evaluation_out(out_dir: Path, force: bool) -> None:
    """-o of evaluate (checked before evaluating): not a campaign, a dataset or a folder of recordings (the
    evaluation is never mixed into them), not under a file, and no evaluation already there unless --force."""
    from analysis.cli_verify import kind_of

    top = out_dir
    while not top.exists() and top.parent != top:
        top = top.parent
    if not top.is_dir():
        raise click.ClickException(f"{out_dir}: {top} is a file, not a directory; choose another -o")
    if out_dir.is_dir():
        kind = kind_of(out_dir)
        if kind in ("campaign", "dataset", "recordings") or (out_dir / "gaits.parquet").exists():
            what = {"campaign": "a campaign directory (journal.jsonl)", "recordings": "a folder of recordings"}.get(
                kind, "a dataset (meta.json, gaits.parquet)")
            raise click.ClickException(f"{out_dir}: {what}; write the evaluation elsewhere (-o a new directory, or "
                                       "leave -o out to write it into MODELS)")
    there = [n for n in EVALUATION_FILES if (out_dir / n).exists()]
    if there and not force:
        raise click.ClickException(f"{out_dir / there[0]}: an evaluation is already there; pass --force to replace "
                                   "it, or choose another -o")


@click.command()
@click.argument("models_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="GRID.parquet")
@click.option("--family", "-f", default="lstm", show_default=True, callback=_family,
              help=f"Which family predicts the grid: {', '.join(family_names())}.")
@click.option("--material", "-m", multiple=True, help="Only these materials (default: all with that family).")
@click.option("--direction", default="forward", show_default=True, type=click.Choice(list(DIRECTIONS)))
@click.option("--threads", type=THREADS, default=1, show_default=True, help="torch intra-op threads.")
@click.option("--force", is_flag=True, help="Replace an existing GRID.parquet.")
def interpolate(models_dir: Path, out: Path, family: str, material: tuple[str, ...], direction: str,
                threads: int, force: bool) -> None:
    """Predict the paper's dense grid (stroke, pitch 0-55 by 1; 0.75-2 Hz by 0.125; offset -22.5..45 by 5.625)."""
    from analysis.models.artifacts import ModelLoadError
    from analysis.models.interpolate import UntrainedDirectionError, write_parquet
    from analysis.models.interpolate import interpolate as run_grid
    from analysis.models.training import torch_threads

    _check_grid_out(out, force)
    t0 = time.perf_counter()
    try:
        with torch_threads(threads):
            table = run_grid(models_dir, family, material or None, DIRECTIONS[direction])
    except (ModelLoadError, UntrainedDirectionError) as exc:
        raise _fail(exc) from None
    try:
        write_parquet(table, out)
    except OSError as exc:
        raise click.ClickException(f"{out}: cannot write the grid ({exc.strerror or exc}); choose a writable -o") \
            from None
    per = table.groupby("material").size()
    click.echo(f"{len(table):,} gaits ({', '.join(f'{m}: {n:,}' for m, n in per.items())}; the described grid has "
               f"{GRID_POINTS:,} per material and direction, the paper counts {PAPER_GRID_COUNT:,}); "
               f"{int(table.attainable.sum()):,} attainable; {time.perf_counter() - t0:.1f} s -> {out}")


def _check_grid_out(out: Path, force: bool) -> None:
    """-o of interpolate: a .parquet file name (the grid is Parquet), not an existing file unless --force, under a
    directory (or a path that can become one); checked before the grid is computed, so nothing is overwritten."""
    if out.suffix != ".parquet":
        raise click.ClickException(f"{out}: the grid is written as Parquet; name the output GRID.parquet (e.g. "
                                   f"-o {out.with_suffix('.parquet')})")
    from bench.outputs import data_directory

    inside = data_directory(out)  # a grid.parquet in a dataset would be read as one of its tables; a campaign's own
    if inside is not None:  # files are its journal's, recordings and log (merge, can-export, view refuse it too)
        raise click.ClickException(f"{out} is inside the {inside[0]} directory {inside[1]}: -o writes nothing there "
                                   "(nothing was written); give a path outside it")
    if out.exists() and not force:
        raise click.ClickException(f"{out}: already exists; choose another -o, or pass --force to replace it")
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise click.ClickException(f"{out}: {parent} is a file, not a directory; choose another -o")
