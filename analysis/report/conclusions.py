"""The report's conclusions, computed from the gaits it is given: each a sentence built from numbers, never written in.

All use the forward gaits with positive power and the figure of merit of Eq. fom4 with the MEASURED stroke amplitude
(`figure_of_merit_tip`, analysis.fom.add_fom_columns). Trends (frequency, offset) compare means over the same gaits:
only the (stroke, pitch, other setting) combinations present at every level enter a mean.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from analysis.report.inputs import material_label, ordered_materials

FOM = "figure_of_merit_tip"


@dataclass(frozen=True)
class Conclusion:
    """One conclusion: a key, the sentence for people and the numbers it was built from (for tests and tables)."""

    key: str
    sentence: str
    values: dict[str, Any] = field(default_factory=dict)


def _usable(gaits: pd.DataFrame) -> pd.DataFrame:
    return gaits[(gaits.direction == 0) & (gaits.power_w > 0) & gaits[FOM].notna()]


def _fmt_gait(row: pd.Series) -> str:
    meas = row.get("measured_stroke_amplitude_deg", np.nan)
    return (f"{material_label(row.material)} at {row.frequency_hz:g} Hz, stroke {row.stroke_amplitude_deg:g}° "
            f"commanded ({meas:.1f}° measured), pitch {row.pitch_amplitude_deg:g}°, SPO "
            f"{row.stroke_pitch_offset_deg:g}°")


def highest_fom_fin(gaits: pd.DataFrame) -> Conclusion:
    """Which fin has the highest figure of merit: ranked by the mean over its gaits, with the maximum beside it."""
    g = _usable(gaits)
    mats = ordered_materials(g.material)
    mean = g.groupby("material")[FOM].mean().reindex(mats)
    best = g.groupby("material")[FOM].max().reindex(mats)
    rank = list(mean.sort_values(ascending=False).index)
    rank_max = list(best.sort_values(ascending=False).index)
    parts = ", ".join(f"{material_label(m)} {mean[m]:.3f} (max {best[m]:.3f})" for m in rank)
    sentence = (f"{material_label(rank[0])} has the highest mean figure of merit: "
                f"{' > '.join(material_label(m) for m in rank)}, mean (max) η = {parts}.")
    if rank_max[0] != rank[0]:
        sentence += f" By the single best gait {material_label(rank_max[0])} leads instead ({best[rank_max[0]]:.3f})."
    return Conclusion("highest_fom_fin", sentence, {"ranking": rank, "ranking_by_max": rank_max,
                                                    "mean": mean.to_dict(), "max": best.to_dict()})


def most_efficient_gait(gaits: pd.DataFrame) -> Conclusion:
    """The gait with the highest figure of merit (measured v), and what the commanded amplitude would have picked."""
    g = _usable(gaits)
    row = g.loc[g[FOM].idxmax()]
    inside = "inside" if bool(row.get("attainable", True)) else "outside"
    flags = str(row.get("flags", "") or "") or "none"
    sentence = (f"The most efficient gait is {_fmt_gait(row)}: η = {row[FOM]:.3f} (thrust {row.thrust_n:.2f} N, "
                f"power {row.power_w:.2f} W), {inside} the attainable region of Eq. 1; quality flags: {flags}.")
    values = {"gait_id": row.get("gait_id"), "material": row.material, "fom": float(row[FOM]),
              "frequency_hz": float(row.frequency_hz), "stroke_deg": float(row.stroke_amplitude_deg),
              "pitch_deg": float(row.pitch_amplitude_deg), "offset_deg": float(row.stroke_pitch_offset_deg)}
    cmd = g.dropna(subset=["figure_of_merit_tip_commanded"])
    if not cmd.empty:
        alt = cmd.loc[cmd.figure_of_merit_tip_commanded.idxmax()]
        values["commanded_pick"] = alt.get("gait_id")
        if alt.name != row.name:
            sentence += (f" With the commanded amplitude in v the pick would be {_fmt_gait(alt)} "
                         f"(η {alt.figure_of_merit_tip_commanded:.3f} commanded, {alt[FOM]:.3f} measured).")
    return Conclusion("most_efficient_gait", sentence, values)


def _trend(gaits: pd.DataFrame, level: str, match: list[str]) -> dict[str, pd.Series]:
    """Per material: mean FoM per value of `level` over the `match` combinations present at every level."""
    out = {}
    for m in ordered_materials(gaits.material):
        piv = gaits[gaits.material == m].pivot_table(index=match, columns=level, values=FOM, aggfunc="mean")
        piv = piv.dropna()
        if piv.shape[1] >= 2 and len(piv):
            out[m] = piv.mean().sort_index()
    return out


def _direction(series: pd.Series) -> str:
    d = np.diff(series.to_numpy())
    return "rises" if (d > 0).all() else "falls" if (d < 0).all() else "is not monotonic"


def fom_vs_frequency(gaits: pd.DataFrame) -> Conclusion:
    """Does the figure of merit rise with frequency? Per fin, mean η at each frequency over the same gaits."""
    trends = _trend(_usable(gaits), "frequency_hz", ["stroke_amplitude_deg", "pitch_amplitude_deg",
                                                      "stroke_pitch_offset_deg"])
    if not trends:
        return Conclusion("fom_vs_frequency", "Whether the figure of merit rises with frequency cannot be judged: "
                          "no fin has the same gaits at two frequencies.", {"trend": {}})
    verdict = {m: _direction(s) for m, s in trends.items()}
    parts = "; ".join(f"{material_label(m)} {verdict[m]} ("
                      + " → ".join(f"{v:.3f} at {f:g} Hz" for f, v in s.items()) + ")" for m, s in trends.items())
    agree = set(verdict.values())
    head = (f"The mean figure of merit {agree.pop()} with frequency for every fin" if len(agree) == 1
            else "The mean figure of merit does not move the same way with frequency for every fin")
    return Conclusion("fom_vs_frequency", f"{head}: {parts}.",
                      {"trend": verdict, "means": {m: s.to_dict() for m, s in trends.items()}})


def fom_vs_offset(gaits: pd.DataFrame) -> Conclusion:
    """Is the figure of merit better at more negative stroke-pitch offset? Per fin, mean η at each offset."""
    trends = _trend(_usable(gaits), "stroke_pitch_offset_deg", ["frequency_hz", "stroke_amplitude_deg",
                                                                 "pitch_amplitude_deg"])
    if not trends:
        return Conclusion("fom_vs_offset", "Whether the figure of merit is better at more negative stroke-pitch "
                          "offset cannot be judged: no fin has the same gaits at two offsets.", {"better_negative": {}})
    better = {m: bool(s.iloc[0] > s.iloc[-1]) for m, s in trends.items()}
    best_at = {m: float(s.idxmax()) for m, s in trends.items()}
    parts = "; ".join(f"{material_label(m)} best at SPO {best_at[m]:g}° ("
                      + ", ".join(f"{v:.3f} at {o:g}°" for o, v in s.items()) + ")" for m, s in trends.items())
    yes = [material_label(m) for m, b in better.items() if b]
    if len(yes) == len(better):
        head = "Every fin has a higher mean figure of merit at the most negative offset than at the most positive"
    elif yes:
        head = f"Only {', '.join(yes)} has a higher mean figure of merit at the most negative offset"
    else:
        head = "No fin is better at the most negative offset than at the most positive"
    return Conclusion("fom_vs_offset", f"{head}: {parts}.", {"better_negative": better, "best_at": best_at,
                                                              "means": {m: s.to_dict() for m, s in trends.items()}})


def thrust_and_power(gaits: pd.DataFrame) -> Conclusion:
    """Which fin pushes hardest and which draws most power (maxima over all its gaits)."""
    by = gaits.groupby("material")
    t, p = by.thrust_n.max(), by.power_w.max()
    mats = ordered_materials(gaits.material)
    parts = ", ".join(f"{material_label(m)} {t[m]:.2f} N / {p[m]:.2f} W" for m in mats)
    sentence = (f"{material_label(t.idxmax())} reaches the highest thrust and {material_label(p.idxmax())} draws the "
                f"most power (max thrust / max power: {parts}).")
    return Conclusion("thrust_and_power", sentence, {"max_thrust": t.idxmax(), "max_power": p.idxmax()})


def conclusions(gaits: pd.DataFrame) -> list[Conclusion]:
    """Every conclusion, in the order of the paper's: best fin, best gait, frequency, offset, thrust and power."""
    return [highest_fom_fin(gaits), most_efficient_gait(gaits), fom_vs_frequency(gaits), fom_vs_offset(gaits),
            thrust_and_power(gaits)]
