"""The report's tables: best gaits, material comparison, quality-flag summary, repeatability across runs,
forward-model table and model cards."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from analysis.quality import FLAG_NAMES
from analysis.report.inputs import material_label, ordered_materials

GAIT_VIEW = {
    "material": "material", "frequency_hz": "f (Hz)", "stroke_amplitude_deg": "stroke cmd (deg)",
    "measured_stroke_amplitude_deg": "stroke meas (deg)", "pitch_amplitude_deg": "pitch cmd (deg)",
    "measured_pitch_amplitude_deg": "pitch meas (deg)", "stroke_pitch_offset_deg": "SPO (deg)",
    "direction": "direction", "attainable": "in Eq. 1", "thrust_n": "thrust (N)", "power_w": "power (W)",
    "figure_of_merit_tip": "FoM tip, meas", "figure_of_merit_tip_commanded": "FoM tip, cmd",
    "figure_of_merit": "FoM v=1", "flags": "flags",
}
EVALUATION_VIEW = ("material", "family", "split", "gaits", "thrust_mae_n", "thrust_noise_n", "thrust_vs_noise",
                   "power_mae_w", "power_noise_w", "power_vs_noise", "latency_1_us", "note")


def _view(df: pd.DataFrame) -> pd.DataFrame:
    cols = [c for c in GAIT_VIEW if c in df.columns]
    out = df[cols].rename(columns=GAIT_VIEW).copy()
    out["material"] = out["material"].map(material_label)
    if "direction" in out:
        out["direction"] = np.where(df["direction"].to_numpy() == 0, "forward", "backward")
    return out.reset_index(drop=True)


def best_gaits(gaits: pd.DataFrame, by: str, n: int = 5) -> pd.DataFrame:
    """The `n` best gaits of each material by a column (largest first), in the report's material order."""
    parts = [gaits[gaits.material == m].dropna(subset=[by]).nlargest(n, by) for m in ordered_materials(gaits.material)]
    return _view(pd.concat(parts)) if parts else _view(gaits.head(0))


def material_comparison(gaits: pd.DataFrame) -> pd.DataFrame:
    """Per material: gaits, max thrust, max power, mean and max figure of merit (measured v; commanded and v=1 beside).

    Means are over the forward gaits with positive power (the figure of merit is undefined elsewhere).
    """
    rows = []
    for m in ordered_materials(gaits.material):
        g = gaits[gaits.material == m]
        fwd = g[(g.direction == 0) & (g.power_w > 0)]
        rows.append({
            "material": material_label(m), "gaits": len(g), "max thrust (N)": g.thrust_n.max(),
            "min thrust (N)": g.thrust_n.min(), "max power (W)": g.power_w.max(),
            "mean FoM tip, meas": fwd.figure_of_merit_tip.mean(), "max FoM tip, meas": fwd.figure_of_merit_tip.max(),
            "mean FoM tip, cmd": fwd.figure_of_merit_tip_commanded.mean(),
            "mean FoM v=1": fwd.figure_of_merit.mean(),
        })
    return pd.DataFrame(rows)


def flag_counts(gaits: pd.DataFrame) -> pd.DataFrame:
    """Per material: gaits, clean gaits, and how many gaits carry each quality flag (analysis.quality.FLAG_NAMES)."""
    names = list(FLAG_NAMES) + sorted({f for s in gaits["flags"] for f in str(s).split(",") if f} - set(FLAG_NAMES))
    rows = []
    for m in ordered_materials(gaits.material):
        flags = gaits.loc[gaits.material == m, "flags"].fillna("").astype(str)
        sets = [set(filter(None, s.split(","))) for s in flags]
        row: dict[str, Any] = {"material": material_label(m), "gaits": len(sets), "clean": sum(not s for s in sets)}
        row.update({name: sum(name in s for s in sets) for name in names})
        rows.append(row)
    return pd.DataFrame(rows)


REPEATABILITY_VIEW = {"material": "material", "gait_id": "gait", "runs": "runs", "cycles": "cycles",
                      "thrust_run_sd_n": "thrust run sd (N)", "thrust_cycle_sd_n": "thrust cycle sd (N)",
                      "thrust_ratio": "thrust ratio", "power_run_sd_w": "power run sd (W)",
                      "power_cycle_sd_w": "power cycle sd (W)", "power_ratio": "power ratio"}


def repeatability_view(table: pd.DataFrame) -> pd.DataFrame:
    """analysis.dataset.repeatability for people: per gait measured in several runs, the run-to-run and
    cycle-to-cycle spreads of thrust and power and their ratio (materials by label, largest thrust ratio first)."""
    out = table[[c for c in REPEATABILITY_VIEW if c in table.columns]].rename(columns=REPEATABILITY_VIEW).copy()
    out["material"] = out["material"].map(material_label)
    return out.reset_index(drop=True)


def evaluation_table(models: Path, dataset: Path) -> pd.DataFrame:
    """The forward-model table: MODELS/evaluation.csv when `finbench evaluate` wrote it for this dataset, else computed.

    A CSV left by an evaluation of other inputs would mislead, so it is used only when evaluation.inputs.json beside
    it still matches the dataset's checksum and every card's and weights' sha256 (analysis.report.eval_inputs), and
    its rows carry no "dataset differs" note; otherwise the models are evaluated afresh.
    """
    from analysis.report.eval_inputs import stale_reason

    csv = Path(models) / "evaluation.csv"
    if csv.exists() and stale_reason(models, dataset) is None:
        table = pd.read_csv(csv, keep_default_na=False, na_values=[""])
        if not table.get("note", pd.Series(dtype=str)).astype(str).str.contains("dataset differs").any():
            return table
    import time

    from analysis.models.evaluate import evaluate

    return evaluate(models, dataset, time.perf_counter)


def evaluation_view(table: pd.DataFrame) -> pd.DataFrame:
    """The columns of the evaluation table the report shows."""
    return table[[c for c in EVALUATION_VIEW if c in table.columns]].copy()


COVERAGE_VIEW = {"material": "material", "family": "model", "split": "split", "gaits": "gaits",
                 "thrust_cover90": "thrust cover", "power_cover90": "power cover",
                 "thrust_width90_n": "thrust width (N)", "power_width90_w": "power width (W)",
                 "thrust_spearman": "thrust rho", "power_spearman": "power rho"}


def coverage_view(table: pd.DataFrame) -> pd.DataFrame:
    """The coverage table: per material, model and split, the 90 % intervals' coverage (%), mean width and the
    spread-vs-error Spearman correlation (ensembles); only models with intervals."""
    if "thrust_cover90" not in table.columns:  # an evaluation.csv from before intervals
        return pd.DataFrame(columns=list(COVERAGE_VIEW.values()))
    t = table[table.thrust_cover90.notna()]
    out = t[list(COVERAGE_VIEW)].rename(columns=COVERAGE_VIEW).reset_index(drop=True)
    for c in ("thrust cover", "power cover"):
        out[c] = [f"{100 * v:.1f} %" for v in out[c]]
    return out


def card_summary(cards: list[dict[str, Any]], checksum: str) -> pd.DataFrame:
    """One row per model card: what it is, what it was trained on, and whether that is the report's dataset."""
    rows = []
    for c in cards:
        ds = c.get("dataset", {})
        v = c.get("validity") or {}
        cal = c.get("calibration") or {}
        rows.append({
            "material": c.get("material"), "family": c.get("name") or c.get("family"),
            "trained on this dataset": ds.get("checksum_sha256") == checksum,
            "dataset checksum": str(ds.get("checksum_sha256", ""))[:16],
            "gaits": ds.get("gaits"), "seed": c.get("training", {}).get("seed"),
            "holdout excluded": c.get("training", {}).get("holdout"),
            "directions": ", ".join("backward" if d else "forward" for d in v["directions"]) if v else "unknown",
            "intervals": f"{cal['method']}, {cal['gaits']} gaits ({cal.get('split', '?')})" if cal else "none",
            "weights sha256": str(c.get("weights", {}).get("sha256", ""))[:16],
            "software": c.get("software_version"), "torch": c.get("torch_version"),
        })
    return pd.DataFrame(rows)
