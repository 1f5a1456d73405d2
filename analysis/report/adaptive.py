"""The report's adaptive-campaign section: which gaits the planner measured, in what order, and why (its journal)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd

from analysis.report import figures

LISTED = 40  #: decisions listed in the table (the figure shows every one)


def plan_journals(meta: dict[str, Any]) -> list[tuple[str, dict[str, Any], list[dict[str, Any]]]]:
    """(run key, journal header, planner records) of each run of the dataset that an adaptive campaign made (its
    folder's journal.jsonl has `type: "plan"` records); runs whose folder or journal is gone are left out."""
    out = []
    for key, run in sorted(meta.get("runs", {}).items()):
        path = Path(str(run.get("source", ""))) / "journal.jsonl"
        try:
            lines = path.read_text(encoding="utf-8").splitlines()
        except OSError:
            continue
        records = []
        for line in lines:
            try:
                records.append(json.loads(line))
            except ValueError:
                continue  # a torn last line (bench.journal ignores it too)
        plans = [r for r in records if r.get("type") == "plan"]
        if plans and records and records[0].get("type") == "campaign":
            out.append((key, records[0], plans))
    return out


def decisions_table(plans: list[dict[str, Any]]) -> pd.DataFrame:
    """One row per decision: order, gait, phase, acquisition value, the predicted thrust interval and what the
    gait measured."""
    measured = {r["order"]: r for r in plans if r.get("event") == "measured"}
    rows = []
    for d in (r for r in plans if r.get("event") == "decision"):
        p, m = d.get("predicted", {}), measured.get(d["order"], {})
        v = m.get("values", {})
        rows.append({"order": d["order"], "gait": d["gait_id"], "phase": d["phase"],
                     "acquisition": d.get("acquisition"),
                     "predicted T (N) [90 %]": (f"{p['thrust_n']:.3f} [{p['thrust_n_lo90']:.3f}, "
                                                f"{p['thrust_n_hi90']:.3f}]") if "thrust_n" in p else "",
                     "measured T (N)": v.get("thrust_n", "failed" if "failed" in m else ""),
                     "measured P (W)": v.get("power_w", "")})
    return pd.DataFrame(rows)


def order_figure(key: str, plans: list[dict[str, Any]]) -> plt.Figure:
    """The measured gaits coloured by the order they were measured in (stroke-pitch and frequency-offset)."""
    ds = [r for r in plans if r.get("event") == "decision"]
    g = pd.DataFrame([{**r["gait"], "order": r["order"]} for r in ds])
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, (x, y) in zip(axes, (("stroke_amplitude_deg", "pitch_amplitude_deg"),
                                 ("frequency_hz", "stroke_pitch_offset_deg")), strict=True):
        sc = ax.scatter(g[x], g[y], c=g["order"], cmap="viridis", s=22,
                        marker="o", edgecolors=["k" if d == "backward" else "none" for d in g["direction"]])
        for _, r in g[g.order <= 10].iterrows():
            ax.annotate(str(r["order"]), (r[x], r[y]), fontsize=7, xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
    fig.colorbar(sc, ax=axes, label="measured as gait no.")
    fig.suptitle(f"{key}: gaits measured by the planner, in order (black edge: backward; the first 10 numbered)")
    return fig


def section(meta: dict[str, Any], fig_dir: Path) -> tuple[str, list[str], list[tuple[str, pd.DataFrame]],
                                                          list[tuple[str, Path]]] | None:
    """(title, paragraphs, tables, figures) for the adaptive runs of the dataset; None when it has none."""
    runs = plan_journals(meta)
    if not runs:
        return None
    text, tabs, figs = [], [], []
    for i, (key, header, plans) in enumerate(runs):
        stop = [r for r in plans if r.get("event") == "stop"]
        n = len([r for r in plans if r.get("event") == "measured" and "values" in r])
        text.append(f"{key}: strategy {header.get('strategy')}, {n} of {header.get('candidates')} candidate gaits "
                    f"measured (budget {header.get('budget_gaits')})"
                    + (f"; stopped by {stop[-1]['rule']}: {stop[-1]['detail']}" if stop else "; not finished")
                    + ". Gaits the planner did not choose were never measured: the contours between them are the "
                      "models' (docs/campaign.md, 'Adaptive campaigns').")
        table = decisions_table(plans)
        tabs.append((f"{key}: decisions (first {min(LISTED, len(table))} of {len(table)})", table.head(LISTED)))
        figs.append((f"{key}: measured gaits and their order",
                     figures.save(order_figure(key, plans), fig_dir / f"adaptive_order_{i}.png")))
    return "Adaptive campaign: gaits measured and their order", text, tabs, figs
