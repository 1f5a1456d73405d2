"""`finbench train`, `finbench evaluate` and `finbench interpolate`: the forward models from the command line."""

from __future__ import annotations

import time
from contextlib import nullcontext
from pathlib import Path

import click

from analysis.models.families import UnknownFamilyError, family_names, get_family
from domain.tables import GRID_POINTS, PAPER_GRID_COUNT

DIRECTIONS = {"forward": (0,), "backward": (1,), "both": (0, 1)}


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


def _family_list(ctx: click.Context, param: click.Parameter, value: str) -> tuple[str, ...]:
    """--family for train: 'all' (every registered family, in registry order) or a comma-separated list."""
    return family_names() if value == "all" else _checked(tuple(f.strip() for f in value.split(",")))


def _family(ctx: click.Context, param: click.Parameter, value: str | tuple[str, ...]) -> str | tuple[str, ...]:
    """--family for evaluate (several) and interpolate (one): registered families only."""
    _checked(value if isinstance(value, tuple) else (value,))
    return value


@click.command()
@click.argument("dataset", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--material", "-m", multiple=True, help="Material(s) to train (default: every material in DATASET).")
@click.option("--family", "-f", "families", default="all", show_default=True, callback=_family_list,
              help=f"{' | '.join(family_names())} | all (comma-separated list allowed).")
@click.option("-o", "--out", "models_dir", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="MODELS directory (MATERIAL/FAMILY.pt + .json are written there).")
@click.option("--seed", default=0, show_default=True, help="Training seed (same seed, same weights).")
@click.option("--max-epochs", type=int, default=None, help="Cap on epochs (default: per family).")
@click.option("--patience", default=150, show_default=True, help="Early-stopping patience in epochs.")
@click.option("--threads", default=1, show_default=True, help="torch intra-op threads.")
@click.option("--device", default="auto", show_default=True, type=click.Choice(["auto", "cpu", "cuda"]),
              help="auto: a CUDA GPU when present, else CPU.")
@click.option("--holdout/--no-holdout", default=True, show_default=True,
              help="Exclude the paper's holdout (1.25 Hz, offset 0, amplitude 25 deg) from training.")
@click.option("--force", is_flag=True, help="Replace models already in MODELS.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bars.")
def train(dataset: Path, material: tuple[str, ...], families: tuple[str, ...], models_dir: Path, seed: int,
          max_epochs: int | None, patience: int, threads: int, device: str, holdout: bool, force: bool,
          quiet: bool) -> None:
    """Train forward models (gait -> thrust, power) on DATASET for each material and family."""

    from analysis.dataset import DatasetError
    from analysis.models.artifacts import model_paths, save_model
    from analysis.models.data import dataset_materials, load_material
    from analysis.models.training import TrainSettings
    from analysis.models.training import train as train_one

    try:
        materials = material or dataset_materials(dataset)
        datas = {m: load_material(dataset, m) for m in materials}
    except (DatasetError, OSError) as exc:
        raise _fail(exc) from None
    existing = [p for m in materials for f in families for p in model_paths(models_dir, m, f) if p.exists()]
    if existing and not force:
        raise click.ClickException(f"{existing[0]}: a model is already there (and {len(existing) - 1} more files); "
                                   f"pass --force to replace, or choose another -o")
    settings = TrainSettings(seed=seed, max_epochs=max_epochs, patience=patience, threads=threads, device=device,
                             holdout=holdout)
    for m in materials:
        data = datas[m]
        counts = data.split(holdout).counts()
        click.echo(f"{m}: {len(data.gaits)} gaits; holdout {counts['holdout']}, train {counts['train']}, "
                   f"validation {counts['val']}, test {counts['test']}")
        for f in families:
            t0 = time.perf_counter()
            try:
                model, report = train_one(data, f, settings, progress=not quiet)
                card = save_model(model, data, report, models_dir, overwrite=force)
            except (DatasetError, FileExistsError) as exc:
                raise _fail(exc) from None
            tm, hm = report["metrics"]["test"], report["metrics"]["holdout"]
            click.echo(f"  {f:8s} test {tm['thrust_mae_n']:.4f} N {tm['power_mae_w']:.4f} W | holdout "
                       f"{hm['thrust_mae_n']:.4f} N {hm['power_mae_w']:.4f} W | {time.perf_counter() - t0:6.1f} s "
                       f"-> {card}")


@click.command()
@click.argument("models_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.argument("dataset", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--out", "out_dir", type=click.Path(file_okay=False, path_type=Path), default=None,
              help="Where evaluation.md and evaluation.csv go (default: MODELS).")
@click.option("--family", "-f", multiple=True, callback=_family,
              help=f"Only these families (default: all found): {', '.join(family_names())}.")
def evaluate(models_dir: Path, dataset: Path, out_dir: Path | None, family: tuple[str, ...]) -> None:
    """The paper's model table for every model in MODELS on DATASET: test split and holdout, against the noise."""
    from analysis.dataset import DatasetError
    from analysis.models.artifacts import ModelLoadError
    from analysis.models.evaluate import evaluate as run_evaluation
    from analysis.models.evaluate import ranking, to_markdown, to_text

    try:
        table = run_evaluation(models_dir, dataset, time.perf_counter, family or None)
    except (ModelLoadError, DatasetError) as exc:
        raise _fail(exc) from None
    out_dir = out_dir or models_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    click.echo(to_text(table))
    click.echo("noise = mean cycle-to-cycle std over the used cycles; *_vs_noise = error / noise; "
               "*_truth = error against the simulator's noise-free truth (where the dataset has it)")
    for split in ("test", "holdout"):
        click.echo(f"ranking by thrust error ({split}): {' < '.join(ranking(table, split))}")
    (out_dir / "evaluation.md").write_text(to_markdown(table))
    table.to_csv(out_dir / "evaluation.csv", index=False)
    click.echo(f"wrote {out_dir / 'evaluation.md'} and {out_dir / 'evaluation.csv'}")


@click.command()
@click.argument("models_dir", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("-o", "--out", required=True, type=click.Path(dir_okay=False, path_type=Path), help="GRID.parquet")
@click.option("--family", "-f", default="lstm", show_default=True, callback=_family,
              help=f"Which family predicts the grid: {', '.join(family_names())}.")
@click.option("--material", "-m", multiple=True, help="Only these materials (default: all with that family).")
@click.option("--direction", default="forward", show_default=True, type=click.Choice(list(DIRECTIONS)))
@click.option("--threads", type=int, default=None, help="torch threads (default: torch's own choice).")
def interpolate(models_dir: Path, out: Path, family: str, material: tuple[str, ...], direction: str,
                threads: int | None) -> None:
    """Predict the paper's dense grid (stroke, pitch 0-55 by 1; 0.75-2 Hz by 0.125; offset -22.5..45 by 5.625)."""
    from analysis.models.artifacts import ModelLoadError
    from analysis.models.interpolate import interpolate as run_grid
    from analysis.models.interpolate import write_parquet
    from analysis.models.training import torch_threads

    t0 = time.perf_counter()
    try:
        with torch_threads(threads) if threads else nullcontext():
            table = run_grid(models_dir, family, material or None, DIRECTIONS[direction])
    except ModelLoadError as exc:
        raise _fail(exc) from None
    write_parquet(table, out)
    per = table.groupby("material").size()
    click.echo(f"{len(table):,} gaits ({', '.join(f'{m}: {n:,}' for m, n in per.items())}; the described grid has "
               f"{GRID_POINTS:,} per material and direction, the paper counts {PAPER_GRID_COUNT:,}); "
               f"{int(table.attainable.sum()):,} attainable; {time.perf_counter() - t0:.1f} s -> {out}")
