"""Assemble the report: PNGs in REPORT_DIR/figures, a self-contained report.html (images embedded) and report.md."""

from __future__ import annotations

import base64
import html
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.report import figures, tables
from analysis.report.adaptive import section as plan_section
from analysis.report.conclusions import Conclusion, conclusions
from analysis.report.grid import FREQUENCY_ROWS_HZ, OFFSET_FIGURE_FREQUENCY_HZ, OFFSET_ROWS_DEG
from analysis.report.inputs import ReportInputs
from domain.attainable import describe

CSS = """body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:.5em 0 1.5em;font-size:13px}th,td{border:1px solid #bbb;padding:3px 7px}
th{background:#eee}td{text-align:right}td:first-child{text-align:left}img{max-width:100%;border:1px solid #ddd}
code{background:#f4f4f4;padding:0 3px}.note{color:#555;font-size:13px}"""

FOM_TEXT = (
    "Figure of merit (paper Eq. fom1): η = F v / P, cycle-mean thrust F (N) times a velocity v over cycle-mean power "
    "P (W). Eq. fom4: v = 2π (4Φ/360) r_tip f, the mean fin-tip speed. Φ is the MEASURED stroke amplitude unless "
    "a column says 'cmd': outside the attainable region of Eq. 1 the fin reaches far less than commanded, and a "
    "commanded Φ inflates the figure of merit of exactly the gaits that fail to reach it. 'FoM v=1' uses v = 1 m/s "
    "(relative comparison). Non-dimensional loss (Eq. fom6): L_η = |T_target - T_pred| v / P (used by the inverse "
    "search; analysis.fom.efficiency_loss)."
)


@dataclass
class Section:
    """A heading with paragraphs, tables and figures, rendered to both HTML and Markdown."""

    title: str
    paragraphs: list[str]
    tables: list[tuple[str, pd.DataFrame]]
    figures: list[tuple[str, Path]]


def _cell(v: object) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        return "-" if not np.isfinite(v) else f"{v:.4g}"
    return "" if v is None else str(v)


def _md_table(df: pd.DataFrame) -> str:
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    sep = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(_cell(v).replace("|", "/") for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, sep, *body])


def _html_table(df: pd.DataFrame) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in df.columns)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_cell(v))}</td>" for v in row) + "</tr>"
                   for row in df.itertuples(index=False))
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _nearest(values: pd.Series, target: float) -> float:
    u = np.unique(values.to_numpy(float))
    return float(u[np.argmin(np.abs(u - target))])


def _figures(inp: ReportInputs, fig_dir: Path, tick: Callable[[str], None]) -> tuple[list[Section], list[str]]:
    """Draw every contour figure from the measured table and, with models, from the dense grid."""
    fwd, mats, notes = inp.forward, inp.materials, []
    sources = [("measured", figures.measured_source(fwd), None)]
    if inp.grid is not None:
        sources.append(("model", figures.grid_source(inp.grid, inp.family or "?", fwd), inp.grid))
    sections = []
    for name, src, grid in sources:
        if grid is None:
            f = _nearest(fwd.frequency_hz, inp.frequency_hz)
            o = _nearest(fwd.stroke_pitch_offset_deg, inp.offset_deg)
            if (f, o) != (inp.frequency_hz, inp.offset_deg):
                notes.append(f"The dataset has no gaits at {inp.frequency_hz:g} Hz, SPO {inp.offset_deg:g}°: the "
                             f"measured contours use the nearest, {f:g} Hz, SPO {o:g}°.")
            o0 = _nearest(fwd.stroke_pitch_offset_deg, 0.0)
            freqs = sorted(fwd.loc[np.isclose(fwd.stroke_pitch_offset_deg, o0), "frequency_hz"].unique())
            f15 = _nearest(fwd.frequency_hz, OFFSET_FIGURE_FREQUENCY_HZ)
            offs = sorted(fwd.loc[np.isclose(fwd.frequency_hz, f15), "stroke_pitch_offset_deg"].unique())
        else:
            f, o, o0, f15 = inp.frequency_hz, inp.offset_deg, 0.0, OFFSET_FIGURE_FREQUENCY_HZ
            freqs, offs = list(FREQUENCY_ROWS_HZ), list(OFFSET_ROWS_DEG)
        tick(f"{name} contours")
        paths = [
            (f"Thrust, power and figure of merit at {f:g} Hz, SPO {o:g}° ({name})",
             figures.save(figures.contour_grid(src, mats, f, o), fig_dir / f"{name}_contours_f{f:g}_spo{o:g}.png")),
            (f"Figure of merit across frequencies at SPO {o0:g}° ({name})",
             figures.save(figures.fom_across_frequencies(src, mats, [float(x) for x in freqs], o0),
                          fig_dir / f"{name}_fom_frequencies.png")),
            (f"Figure of merit across offsets at {f15:g} Hz ({name})",
             figures.save(figures.fom_across_offsets(src, mats, [float(x) for x in offs], f15),
                          fig_dir / f"{name}_fom_offsets.png")),
        ]
        text = [f"Source: {src.label}. Axes are commanded amplitudes; the white dashed lines are Eq. 1's limits "
                f"({describe()}): the attainable region lies below and left of them.",
                _frequencies_chosen(inp, grid is not None, f, [float(x) for x in freqs], o0, f15)]
        if grid is not None:
            text.append("Model contours: thrust and power predicted for every 1° of stroke and pitch; v for the "
                        "figure of merit from the measured stroke amplitude interpolated from the dataset "
                        "(analysis.report.grid; frequencies outside the dataset's take the nearest measured one; "
                        "outside the measured gaits' hull it is undefined and the figure of merit blank).")
            text.append("Blank regions are outside the model's validity domain (its card: the directions and "
                        "input ranges it was trained on and the distance to the nearest training gait, "
                        "docs/models.md): the model is not drawn where it never saw data. White dots: the "
                        "measured gaits of that slice.")
            text += inp.domain_notes
            fs = sorted(fwd.frequency_hz.unique())
            os_ = sorted(fwd.stroke_pitch_offset_deg.unique())
            text.append(f"The dataset holds frequencies {', '.join(f'{x:g}' for x in fs)} Hz and offsets "
                        f"{', '.join(f'{x:g}' for x in os_)}°: model rows outside {fs[0]:g}-{fs[-1]:g} Hz or "
                        f"{os_[0]:g}-{os_[-1]:g}° are extrapolation, not interpolation.")
        sections.append(Section(f"Contours ({name})", text, [], paths))
    return sections, notes


def _frequencies_chosen(inp: ReportInputs, model: bool, f: float, rows: list[float], o0: float, f15: float) -> str:
    """The sentence that says which frequencies these figures show, and why."""
    asked = f"{inp.frequency_hz:g} Hz"
    if model:
        return (f"Frequencies chosen: the 3 x 3 contours at {f:g} Hz (the report's --frequency); the frequency "
                f"figure's rows at {', '.join(f'{x:g}' for x in rows)} Hz and the offset figure at {f15:g} Hz (the "
                "paper's figures: a model can be evaluated at any frequency, so its figures use the paper's exactly; "
                "the measured figures take the nearest measured frequency instead).")
    why = "the report's --frequency" if np.isclose(f, inp.frequency_hz) else f"the measured frequency nearest {asked}"
    why15 = ("the paper's offset figure frequency" if np.isclose(f15, OFFSET_FIGURE_FREQUENCY_HZ)
             else f"the measured frequency nearest the paper's {OFFSET_FIGURE_FREQUENCY_HZ:g} Hz")
    return (f"Frequencies chosen: the 3 x 3 contours at {f:g} Hz ({why}); the frequency figure's rows at every "
            f"measured frequency with gaits at SPO {o0:g}° ({', '.join(f'{x:g}' for x in rows)} Hz); the offset "
            f"figure at {f15:g} Hz ({why15}).")


def _repeatability(inp: ReportInputs) -> Section:
    """Run-to-run against cycle-to-cycle spread per gait measured in several runs (analysis.dataset)."""
    from analysis.dataset import DatasetError, repeatability

    try:
        table = repeatability(inp.dataset)
    except DatasetError as exc:
        return Section("Repeatability", [f"Not computed: {exc}"], [], [])
    runs = inp.meta.get("runs", {})
    if table.empty:
        return Section("Repeatability", [f"Every gait of this dataset was measured in one run ({len(runs) or 1} "
                                         "run(s) in all): run-to-run repeatability cannot be judged. Extract two "
                                         "campaigns of the same fin into one dataset to see it."], [], [])
    text = [f"{len(table)} gaits were measured in more than one run ({'; '.join(runs)}). Their rows in the other "
            "tables pool every run's used cycles. Per gait: the run-to-run spread (standard deviation of the run "
            "means), the cycle-to-cycle spread (pooled within-run standard deviation), and their ratio to what "
            "cycle noise alone would give the run means (cycle sd / sqrt(cycles per run)): about 1 when the runs "
            "agree within the noise, well above 1 when the fin or the bench changed between runs.",
            f"Median ratio: thrust {table.thrust_ratio.median():.2f}, power {table.power_ratio.median():.2f}."]
    return Section("Repeatability", text, [("Run-to-run against cycle-to-cycle spread",
                                            tables.repeatability_view(table))], [])


def _sections(inp: ReportInputs, fig_dir: Path, tick: Callable[[str], None]) -> tuple[list[Section],
                                                                                      list[Conclusion]]:
    tick("conclusions")
    found = conclusions(inp.gaits)
    contour_sections, notes = _figures(inp, fig_dir, tick)
    tick("tables")
    settings = pd.DataFrame(list(inp.settings().items()), columns=["input / setting", "value"])
    out = [
        Section("Inputs", ["Two reports with the same dataset checksum, model cards and settings show the same data."],
                [("", settings)], []),
        Section("Conclusions (computed from this dataset)", [c.sentence for c in found] + notes, [], []),
        Section("Figure of merit", [FOM_TEXT], [], []),
        *contour_sections,
        Section("Material comparison", ["Means over the forward gaits with positive power."],
                [("", tables.material_comparison(inp.gaits))], []),
        Section("Best gaits", [], [("By figure of merit (tip speed, measured stroke amplitude)",
                                    tables.best_gaits(inp.gaits, "figure_of_merit_tip")),
                                   ("By thrust", tables.best_gaits(inp.gaits, "thrust_n"))], []),
        Section("Quality flags", ["Gaits per flag (docs/extraction.md); flagged gaits stay in every table and figure."],
                [("", tables.flag_counts(inp.gaits))], []),
        _repeatability(inp),
    ]
    adaptive = plan_section(inp.meta, fig_dir)  # the measured gaits and their order (issue 17)
    if adaptive is not None:
        out.append(Section(*adaptive))
    if inp.evaluation is not None:
        model_tables = [("Model table", tables.evaluation_view(inp.evaluation))]
        coverage = tables.coverage_view(inp.evaluation)
        text = ["Errors on the test split and the paper's holdout, the noise floor beside each (finbench evaluate, "
                "docs/models.md)."]
        if len(coverage):
            model_tables.append(("Prediction intervals (90 %, conformal)", coverage))
            text.append("Prediction intervals: conformal, calibrated on gaits the models did not train on "
                        "(by default leave-one-plane-out folds drawn like the paper's holdout, docs/models.md); "
                        "'cover' is the share of gaits whose measured value lies inside the model's 90 % interval "
                        "(target 90 %), 'width' the mean interval width, 'rho' the Spearman rank correlation "
                        "between an ensemble's spread and its error (higher: the spread tells good predictions "
                        "from poor ones).")
        model_tables.append(("Model cards", tables.card_summary(inp.cards, inp.checksum)))
        figs = []
        if inp.parity is not None and len(inp.parity):
            tick("parity plot")
            mats = [m for m in inp.materials if m in set(inp.parity.material)]
            figs.append((f"Parity: {inp.family} against the measured gaits (test split and holdout)",
                         figures.save(figures.parity(inp.parity, mats, inp.evaluation[
                             inp.evaluation.family.isin(set(inp.parity.model))]), fig_dir / "model_parity.png")))
        out.append(Section("Forward models", text, model_tables, figs))
    return out, found


def _embed(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


def render_html(sections: list[Section]) -> str:
    """One HTML page, no scripts, no network: every image embedded as a data URI."""
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>finbench report</title>",
             f"<style>{CSS}</style></head><body><h1>finbench report</h1>"]
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2>")
        if s.title.startswith("Conclusions"):
            parts.append("<ol>" + "".join(f"<li>{html.escape(p)}</li>" for p in s.paragraphs) + "</ol>")
        else:
            parts += [f"<p>{html.escape(p)}</p>" for p in s.paragraphs]
        for caption, df in s.tables:
            parts += ([f"<h3>{html.escape(caption)}</h3>"] if caption else []) + [_html_table(df)]
        for caption, path in s.figures:
            parts.append(f"<h3>{html.escape(caption)}</h3><p class='note'>file: figures/{html.escape(path.name)}</p>"
                         f"<img alt='{html.escape(caption)}' src='{_embed(path)}'>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def render_markdown(sections: list[Section]) -> str:
    """The same report as Markdown, the PNGs referenced beside it (figures/)."""
    lines = ["# finbench report", ""]
    for s in sections:
        lines += [f"## {s.title}", ""]
        numbered = s.title.startswith("Conclusions")
        lines += [f"{i + 1}. {p}" if numbered else f"{p}\n" for i, p in enumerate(s.paragraphs)]
        lines += [""] if numbered else []
        for caption, df in s.tables:
            lines += ([f"### {caption}", ""] if caption else []) + [_md_table(df), ""]
        for caption, path in s.figures:
            lines += [f"### {caption}", "", f"![{caption}](figures/{path.name})", ""]
    return "\n".join(lines)


def build_report(inp: ReportInputs, out_dir: Path | str,
                 progress: Callable[[str], None] | None = None) -> tuple[Path, list[Conclusion]]:
    """Write REPORT_DIR (report.html, report.md, figures/*.png) via a partial directory renamed into place."""
    out_dir = Path(out_dir)
    if out_dir.exists() and any(out_dir.iterdir()):
        raise FileExistsError(f"{out_dir}: exists and is not empty; choose a new -o directory or remove it")
    tmp = out_dir.with_name(f".{out_dir.name}.{os.getpid()}.partial")  # unique per process
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "figures").mkdir(parents=True)
    try:
        sections, found = _sections(inp, tmp / "figures", progress or (lambda _: None))
        (progress or (lambda _: None))("writing HTML and Markdown")
        (tmp / "report.html").write_text(render_html(sections), encoding="utf-8")
        (tmp / "report.md").write_text(render_markdown(sections), encoding="utf-8")
        if out_dir.exists():
            out_dir.rmdir()
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir, found
