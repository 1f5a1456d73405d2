"""The report's conclusions follow the data: swap labels or reverse a trend and the sentence changes with it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from analysis.fom import add_fom_columns
from analysis.report.conclusions import (
    fom_vs_frequency,
    fom_vs_offset,
    highest_fom_fin,
    most_efficient_gait,
    thrust_and_power,
)
from analysis.report.inputs import load_inputs, material_label


def _table(rows: list[tuple]) -> pd.DataFrame:
    cols = ["material", "frequency_hz", "stroke_amplitude_deg", "measured_stroke_amplitude_deg",
            "pitch_amplitude_deg", "stroke_pitch_offset_deg", "thrust_n", "power_w"]
    df = pd.DataFrame(rows, columns=cols)
    df["direction"] = 0
    df["flags"] = ""
    df["attainable"] = True
    return add_fom_columns(df)


def test_highest_fom_fin_follows_the_labels(three_fin_dataset: Path) -> None:
    gaits = load_inputs(three_fin_dataset).gaits
    fwd = gaits[(gaits.direction == 0) & (gaits.power_w > 0)]
    expected = fwd.groupby("material").figure_of_merit_tip.mean().sort_values(ascending=False).index.tolist()
    c = highest_fom_fin(gaits)
    assert c.values["ranking"] == expected
    assert c.sentence.startswith(f"{material_label(expected[0])} has the highest mean figure of merit")
    # swap the best and the worst fin's labels: the conclusion must swap with them
    best, worst = expected[0], expected[-1]
    swapped = gaits.assign(material=gaits.material.replace({best: worst, worst: best}))
    c2 = highest_fom_fin(swapped)
    assert c2.values["ranking"][0] == worst and c2.values["ranking"][-1] == best
    assert c2.sentence != c.sentence


def test_most_efficient_gait_uses_the_measured_amplitude() -> None:
    # gait A: F 1.0 N, P 5 W, 30 deg measured at 2 Hz: v = 2 pi (120/360) 0.18125 * 2 = 0.75921; eta = 0.15184
    # gait B: F 1.2 N, P 5 W, commanded 55 deg but only 20 measured at 2 Hz: v = 0.50614; eta = 0.12147
    #         with the commanded 55 deg v = 1.39190 and eta = 0.33406: the commanded amplitude would pick B
    t = _table([("pdms-1-10", 2.0, 30.0, 30.0, 25.0, 0.0, 1.0, 5.0),
                ("rigid", 2.0, 55.0, 20.0, 25.0, 0.0, 1.2, 5.0)])
    c = most_efficient_gait(t)
    assert c.values["material"] == "pdms-1-10"
    assert abs(c.values["fom"] - 0.15184) < 1e-4
    assert "0.152" in c.sentence and "commanded amplitude in v the pick would be rigid nylon" in c.sentence


def _trend_table(fom_by_level: dict[float, float], level: str) -> pd.DataFrame:
    """Two materials, two gaits per level; thrust set so that eta (v = 1 m/s scaled) ranks with the given values."""
    rows = []
    for lvl, k in fom_by_level.items():
        for m in ("rigid", "pdms-1-10"):
            for stroke in (20.0, 30.0):
                f = lvl if level == "frequency_hz" else 1.5
                o = lvl if level == "stroke_pitch_offset_deg" else 0.0
                rows.append((m, f, stroke, stroke, 25.0, o, k / f, 2.0))  # thrust / f cancels v's factor f
    return _table(rows)


def test_fom_vs_frequency_rises_and_falls() -> None:
    up = fom_vs_frequency(_trend_table({1.0: 1.0, 1.5: 1.2, 2.0: 1.5}, "frequency_hz"))
    assert up.values["trend"] == {"rigid": "rises", "pdms-1-10": "rises"}
    assert "rises with frequency for every fin" in up.sentence
    down = fom_vs_frequency(_trend_table({1.0: 1.5, 1.5: 1.2, 2.0: 1.0}, "frequency_hz"))
    assert set(down.values["trend"].values()) == {"falls"}
    mixed = fom_vs_frequency(_trend_table({1.0: 1.0, 1.5: 1.5, 2.0: 1.2}, "frequency_hz"))
    assert set(mixed.values["trend"].values()) == {"is not monotonic"}


def test_fom_vs_offset_follows_the_sign() -> None:
    neg = fom_vs_offset(_trend_table({-22.5: 1.3, 0.0: 1.2, 45.0: 1.0}, "stroke_pitch_offset_deg"))
    assert neg.values["better_negative"] == {"rigid": True, "pdms-1-10": True}
    assert neg.values["best_at"]["rigid"] == -22.5
    pos = fom_vs_offset(_trend_table({-22.5: 1.0, 0.0: 1.2, 45.0: 1.3}, "stroke_pitch_offset_deg"))
    assert pos.values["better_negative"] == {"rigid": False, "pdms-1-10": False}
    assert pos.sentence.startswith("No fin")


def test_single_frequency_cannot_be_judged_and_thrust_power_maxima() -> None:
    t = _trend_table({1.5: 1.0}, "frequency_hz")
    assert "cannot be judged" in fom_vs_frequency(t).sentence
    t.loc[t.material == "rigid", "power_w"] = 9.0
    c = thrust_and_power(t)
    assert c.values["max_power"] == "rigid"
    assert np.isfinite(t.figure_of_merit_tip).all()
