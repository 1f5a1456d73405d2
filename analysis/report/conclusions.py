"""The report's conclusions, computed from the gaits it is given: each a sentence built from numbers, never written in.

All use the forward gaits with positive power and the figure of merit of Eq. fom4 with the MEASURED stroke amplitude
(`figure_of_merit_tip`, analysis.fom.add_fom_columns). Trends (frequency, offset) compare means over the same gaits:
only the (stroke, pitch, other setting) combinations present at every level enter a mean.

A conclusion is drawn only where the data supports it: with one fin there is no ranking of fins (its figures are
stated), and two values closer than the noise are a tie, not a ranking. The noise of a gait's figure of merit is its
standard error from the cycle-to-cycle spreads, se(η)/η = sqrt((se_F/F)^2 + (se_P/P)^2) with se = std / sqrt(cycles
used); a mean over n gaits has sqrt(sum se^2) / n. Two values tie when they differ by less than TIE_SIGMAS standard
errors of the difference (or print the same to three decimals).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from analysis.report.inputs import material_label, ordered_materials

FOM = "figure_of_merit_tip"
TIE_SIGMAS = 2.0  #: a difference within this many standard errors of it is a tie


@dataclass(frozen=True)
class Conclusion:
    """One conclusion: a key, the sentence for people and the numbers it was built from (for tests and tables)."""

    key: str
    sentence: str
    values: dict[str, Any] = field(default_factory=dict)


def _usable(gaits: pd.DataFrame) -> pd.DataFrame:
    return gaits[(gaits.direction == 0) & (gaits.power_w > 0) & gaits[FOM].notna()]


def fom_se(g: pd.DataFrame) -> pd.Series:
    """Per gait: the standard error of its figure of merit from the cycle-to-cycle spreads (0 where a table has
    no spreads: every difference then counts)."""
    n = g["cycles_used"].clip(lower=1) if "cycles_used" in g else pd.Series(1.0, index=g.index)
    rel = pd.Series(0.0, index=g.index)
    for value, spread in (("thrust_n", "thrust_std_n"), ("power_w", "power_std_w")):
        if spread in g:
            se = g[spread].astype(float) / np.sqrt(n.astype(float))
            rel = rel + ((se / g[value].abs().where(g[value].abs() > 0)) ** 2).fillna(0.0)
    return (g[FOM].abs() * np.sqrt(rel)).fillna(0.0)


def _mean_se(se: pd.Series) -> float:
    return float(np.sqrt((se**2).sum()) / max(len(se), 1))


def tied(a: float, b: float, se_a: float, se_b: float) -> bool:
    """Whether two values are equal within the noise (or print the same to three decimals)."""
    return round(a, 3) == round(b, 3) or abs(a - b) <= TIE_SIGMAS * float(np.hypot(se_a, se_b))


def _ranking(values: pd.Series, se: pd.Series) -> str:
    """'A > B = C' from the best down: '=' where neighbours tie within the noise."""
    order = list(values.sort_values(ascending=False).index)
    out = material_label(order[0])
    for prev, m in zip(order, order[1:], strict=False):
        out += (" = " if tied(values[prev], values[m], se[prev], se[m]) else " > ") + material_label(m)
    return out


def _fmt_gait(row: pd.Series) -> str:
    meas = row.get("measured_stroke_amplitude_deg", np.nan)
    return (f"{material_label(row.material)} at {row.frequency_hz:g} Hz, stroke {row.stroke_amplitude_deg:g}° "
            f"commanded ({meas:.1f}° measured), pitch {row.pitch_amplitude_deg:g}°, SPO "
            f"{row.stroke_pitch_offset_deg:g}°")


def highest_fom_fin(gaits: pd.DataFrame) -> Conclusion:
    """Which fin has the highest figure of merit: ranked by the mean over its gaits, with the maximum beside it; ties
    within the noise said as ties; with one fin no ranking, only its figures."""
    g = _usable(gaits)
    mats = ordered_materials(g.material)
    se = fom_se(g)
    mean = g.groupby("material")[FOM].mean().reindex(mats)
    mean_se = se.groupby(g.material).apply(_mean_se).reindex(mats)
    best = g.groupby("material")[FOM].max().reindex(mats)
    best_se = pd.Series({m: float(se[g[g.material == m][FOM].idxmax()]) for m in mats}).reindex(mats)
    rank = list(mean.sort_values(ascending=False).index)
    rank_max = list(best.sort_values(ascending=False).index)
    values = {"ranking": rank, "ranking_by_max": rank_max, "mean": mean.to_dict(), "max": best.to_dict(),
              "mean_se": mean_se.to_dict(), "tie": False}
    if len(mats) == 1:
        m = mats[0]
        values["ranking"] = values["ranking_by_max"] = []
        return Conclusion("highest_fom_fin", f"Only one fin is in this dataset ({material_label(m)}), so fins are not "
                                             f"ranked: its mean figure of merit is η = {mean[m]:.3f} ± "
                                             f"{mean_se[m]:.3f} (max {best[m]:.3f}).", values)
    parts = ", ".join(f"{material_label(m)} {mean[m]:.3f} ± {mean_se[m]:.3f} (max {best[m]:.3f})" for m in rank)
    if tied(mean[rank[0]], mean[rank[1]], mean_se[rank[0]], mean_se[rank[1]]):
        values["tie"] = True
        leaders = [m for m in rank if tied(mean[rank[0]], mean[m], mean_se[rank[0]], mean_se[m])]
        sentence = (f"{' and '.join(material_label(m) for m in leaders)} tie for the highest mean figure of merit "
                    f"(within the noise): {_ranking(mean, mean_se)}, mean ± standard error (max) η = {parts}.")
    else:
        sentence = (f"{material_label(rank[0])} has the highest mean figure of merit: "
                    f"{_ranking(mean, mean_se)}, mean ± standard error (max) η = {parts}.")
    if rank_max[0] != rank[0] and not tied(best[rank_max[0]], best[rank[0]], best_se[rank_max[0]], best_se[rank[0]]):
        sentence += f" By the single best gait {material_label(rank_max[0])} leads instead ({best[rank_max[0]]:.3f})."
    return Conclusion("highest_fom_fin", sentence, values)


def most_efficient_gait(gaits: pd.DataFrame) -> Conclusion:
    """The gait with the highest figure of merit (measured v), and what the commanded amplitude would have picked."""
    g = _usable(gaits)
    row = g.loc[g[FOM].idxmax()]
    inside = "inside" if bool(row.get("attainable", True)) else "outside"
    flags = str(row.get("flags", "") or "") or "none"
    sentence = (f"The most efficient gait is {_fmt_gait(row)}: η = {row[FOM]:.3f} (thrust {row.thrust_n:.2f} N, "
                f"power {row.power_w:.2f} W), {inside} the attainable region of Eq. 1; quality flags: {flags}.")
    se = fom_se(g)
    runner_up = g.drop(index=row.name).sort_values(FOM, ascending=False).head(1)
    if len(runner_up):
        other = runner_up.iloc[0]
        if tied(float(row[FOM]), float(other[FOM]), float(se[row.name]), float(se[other.name])):
            sentence += (f" It ties within the noise with {_fmt_gait(other)} (η = {other[FOM]:.3f}): the data do "
                         "not single out one best gait.")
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
    """Per material: mean FoM per value of `level` over the `match` combinations present at every level (the
    standard error of each mean in the series' attrs["se"])."""
    out = {}
    gaits = gaits.assign(_se2=fom_se(gaits) ** 2)
    for m in ordered_materials(gaits.material):
        g = gaits[gaits.material == m]
        piv = g.pivot_table(index=match, columns=level, values=FOM, aggfunc="mean")
        piv = piv.dropna()
        if piv.shape[1] >= 2 and len(piv):
            var = g.pivot_table(index=match, columns=level, values="_se2", aggfunc="mean").reindex(piv.index)
            series = piv.mean().sort_index()
            series.attrs["se"] = (np.sqrt(var.sum()) / len(piv)).reindex(series.index).fillna(0.0).to_numpy()
            out[m] = series
    return out


def _direction(series: pd.Series) -> str:
    """rises / falls / is not monotonic; steps within the noise are flat: "does not change beyond the noise" when
    every step is, "rises (some steps within the noise)" when the others agree."""
    v = series.to_numpy()
    se = np.asarray(series.attrs.get("se", np.zeros(len(v))), float)
    d = np.diff(v)
    noise = TIE_SIGMAS * np.hypot(se[1:], se[:-1])
    real = np.abs(d) > noise
    if not real.any():
        return "does not change beyond the noise"
    up, down = bool((d[real] > 0).all()), bool((d[real] < 0).all())
    verdict = "rises" if up else "falls" if down else "is not monotonic"
    if verdict != "is not monotonic" and not real.all():
        verdict += " (some steps within the noise)"
    return verdict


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
    who = "every fin" if len(trends) > 1 else material_label(next(iter(trends)))
    head = (f"The mean figure of merit {agree.pop()} with frequency for {who}" if len(agree) == 1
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
    tie = {m: tied(float(s.iloc[0]), float(s.iloc[-1]), float(s.attrs.get("se", [0.0])[0]),
                   float(s.attrs.get("se", [0.0])[-1])) and s.iloc[0] != s.iloc[-1] for m, s in trends.items()}
    better = {m: bool(s.iloc[0] > s.iloc[-1]) and not tie[m] for m, s in trends.items()}
    best_at = {m: float(s.idxmax()) for m, s in trends.items()}
    parts = "; ".join(f"{material_label(m)} best at SPO {best_at[m]:g}° ("
                      + ", ".join(f"{v:.3f} at {o:g}°" for o, v in s.items()) + ")" for m, s in trends.items())
    yes = [material_label(m) for m, b in better.items() if b]
    if all(tie.values()):
        head = ("The mean figure of merit at the most negative and the most positive offset tie within the noise for "
                + ("every fin" if len(trends) > 1 else material_label(next(iter(trends)))))
    elif len(yes) == len(better) and len(better) == 1:
        head = f"{yes[0]} has a higher mean figure of merit at the most negative offset than at the most positive"
    elif len(yes) == len(better):
        head = "Every fin has a higher mean figure of merit at the most negative offset than at the most positive"
    elif yes:
        head = f"Only {', '.join(yes)} has a higher mean figure of merit at the most negative offset"
    else:
        head = "No fin is better at the most negative offset than at the most positive"
    return Conclusion("fom_vs_offset", f"{head}: {parts}.", {"better_negative": better, "best_at": best_at, "tie": tie,
                                                              "means": {m: s.to_dict() for m, s in trends.items()}})


def thrust_and_power(gaits: pd.DataFrame) -> Conclusion:
    """Which fin pushes hardest and which draws most power (maxima over all its gaits); with one fin, its maxima."""
    by = gaits.groupby("material")
    t, p = by.thrust_n.max(), by.power_w.max()
    mats = ordered_materials(gaits.material)
    parts = ", ".join(f"{material_label(m)} {t[m]:.2f} N / {p[m]:.2f} W" for m in mats)
    if len(mats) == 1:
        return Conclusion("thrust_and_power", f"{material_label(mats[0])} reaches {t[mats[0]]:.2f} N of thrust at "
                                              f"most and draws {p[mats[0]]:.2f} W at most (one fin: no comparison).",
                          {"max_thrust": mats[0], "max_power": mats[0]})
    n = gaits["cycles_used"].clip(lower=1) if "cycles_used" in gaits else pd.Series(1.0, index=gaits.index)

    def leader(col: str, spread: str, best: pd.Series) -> str:
        se = (gaits[spread] / np.sqrt(n)).fillna(0.0) if spread in gaits else pd.Series(0.0, index=gaits.index)
        at = {m: float(se[gaits[gaits.material == m][col].idxmax()]) for m in mats}
        top = best.idxmax()
        ties = [m for m in mats if m == top or tied(best[top], best[m], at[top], at[m])]
        return " and ".join(material_label(m) for m in ties) + (" (a tie within the noise)" if len(ties) > 1 else "")

    sentence = (f"{leader('thrust_n', 'thrust_std_n', t)} reaches the highest thrust and "
                f"{leader('power_w', 'power_std_w', p)} draws the most power (max thrust / max power: {parts}).")
    return Conclusion("thrust_and_power", sentence, {"max_thrust": t.idxmax(), "max_power": p.idxmax()})


def conclusions(gaits: pd.DataFrame) -> list[Conclusion]:
    """Every conclusion, in the order of the paper's: best fin, best gait, frequency, offset, thrust and power."""
    return [highest_fom_fin(gaits), most_efficient_gait(gaits), fom_vs_frequency(gaits), fom_vs_offset(gaits),
            thrust_and_power(gaits)]
