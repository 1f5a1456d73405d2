"""With --models: the model cards, the forward-model table and the dense contour slices, attached to the inputs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from analysis.report.grid import add_grid_fom, predict_slices, read_grid_slices, slice_points
from analysis.report.inputs import ReportInputs
from analysis.report.tables import evaluation_table

#: families tried, in order, when the requested one is missing (the paper's best first)
FALLBACK = ("lstm", "dnn", "cnn", "mlp", "quartic", "linear")


def pick_family(cards: dict[str, set[str]], materials: list[str], wanted: str) -> str:
    """`wanted` when every material has it, else the first FALLBACK family covering the most materials."""
    def cover(f: str) -> int:
        return sum(f in cards.get(m, set()) for m in materials)

    if cover(wanted) == len(materials):
        return wanted
    best = max((wanted, *FALLBACK), key=cover)
    if cover(best) == 0:
        raise ValueError(f"no model under MODELS for {', '.join(materials)}; train with `finbench train`")
    return best


def attach_models(inp: ReportInputs, models: Path, family: str, grid_path: Path | None,
                  step: Callable[[str], None]) -> None:
    """Fill inp.cards, inp.evaluation and inp.grid (dense slices with the figure of merit) from MODELS."""
    from analysis.models.artifacts import find_cards, read_card

    models = Path(models)
    if not models.is_dir():
        raise ValueError(f"{models}: no such MODELS directory; train with `finbench train DATASET -o {models}`")
    paths = find_cards(models)
    if not paths:
        raise ValueError(f"{models}: no model cards (MATERIAL/FAMILY.json); train with `finbench train`")
    inp.cards = [read_card(p) for p in paths]
    have: dict[str, set[str]] = {}
    for c in inp.cards:
        have.setdefault(c["material"], set()).add(c["family"])
    mats = [m for m in inp.materials if m in have]
    inp.models, inp.family = models, pick_family(have, mats, family)
    if inp.family != family:
        step(f"no {family} model for every material: contours from {inp.family}")
    step("forward-model table (finbench evaluate)")
    inp.evaluation = evaluation_table(models, inp.dataset)
    points = slice_points(inp.frequency_hz, inp.offset_deg)
    with_family = [m for m in mats if inp.family in have[m]]
    if grid_path is not None:
        step(f"contour slices from {grid_path}")
        grid = read_grid_slices(grid_path, with_family, points)
        inp.grid_source = f"interpolation grid {grid_path} ({inp.family}), stroke and pitch by 1 deg"
    else:
        step(f"predicting {len(points)} dense slices per material with {inp.family}")
        grid = predict_slices(models, inp.family, with_family, points)
        inp.grid_source = f"forward model {inp.family}: dense grid (stroke and pitch by 1 deg) predicted for the report"
    inp.grid = add_grid_fom(grid, inp.gaits, inp.r_tip_m)
