"""add_fom_columns and r_tip_from against a hand computation on three gaits (the arithmetic is written out)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.fom import R_TIP_M, add_fom_columns, r_tip_from


def _three_gaits() -> pd.DataFrame:
    return pd.DataFrame({
        "frequency_hz": [2.0, 1.5, 1.0],
        "stroke_amplitude_deg": [40.0, 55.0, 15.0],  # commanded
        "measured_stroke_amplitude_deg": [35.0, 30.0, 14.0],  # gait 2 is far outside Eq. 1 (stroke limit 52 at 1.5 Hz)
        "thrust_n": [1.2, 0.9, -0.2],
        "power_w": [6.0, 7.5, 2.0],
    })


def test_three_gaits_by_hand() -> None:
    out = add_fom_columns(_three_gaits())
    # measured tip speed v = 2 pi (4 Phi / 360) r_tip f, r_tip = 0.18125 m:
    #   gait 1: 2 pi (140/360) 0.18125 * 2.0 = 0.885755 m/s
    #   gait 2: 2 pi (120/360) 0.18125 * 1.5 = 0.569414 m/s
    #   gait 3: 2 pi ( 56/360) 0.18125 * 1.0 = 0.177151 m/s
    assert out.tip_speed_m_s.to_numpy() == pytest.approx([0.885755, 0.569414, 0.177151], abs=1e-6)
    # commanded: 2 pi (160/360) 0.18125 * 2 = 1.012291; 2 pi (220/360) 0.18125 * 1.5 = 1.043925;
    #            2 pi (60/360) 0.18125 * 1 = 0.189805
    assert out.tip_speed_commanded_m_s.to_numpy() == pytest.approx([1.012291, 1.043925, 0.189805], abs=1e-6)
    # Eq. fom1, v = 1 m/s: 1.2/6 = 0.2; 0.9/7.5 = 0.12; -0.2/2 = -0.1
    assert out.figure_of_merit.to_numpy() == pytest.approx([0.2, 0.12, -0.1])
    # Eq. fom4, measured: 1.2 * 0.885755 / 6 = 0.177151; 0.9 * 0.569414 / 7.5 = 0.068330;
    #                     -0.2 * 0.177151 / 2 = -0.017715
    assert out.figure_of_merit_tip.to_numpy() == pytest.approx([0.177151, 0.068330, -0.017715], abs=1e-6)
    # commanded: 1.2 * 1.012291 / 6 = 0.202458; 0.9 * 1.043925 / 7.5 = 0.125271; -0.2 * 0.189805 / 2 = -0.018980
    assert out.figure_of_merit_tip_commanded.to_numpy() == pytest.approx([0.202458, 0.125271, -0.018980], abs=1e-6)
    # the gait that fails to reach its amplitude is inflated most by the commanded amplitude: 55/30 = 1.83x
    ratio = out.figure_of_merit_tip_commanded / out.figure_of_merit_tip
    assert ratio.to_numpy() == pytest.approx([40 / 35, 55 / 30, 15 / 14])
    assert "figure_of_merit_tip" not in _three_gaits().columns  # the input is not modified


def test_r_tip_scales_and_zero_power_is_nan() -> None:
    g = _three_gaits()
    g.loc[2, "power_w"] = 0.0
    out = add_fom_columns(g, r_tip_m=2 * R_TIP_M)
    # doubling r_tip doubles v: 2 * 0.177151 = 0.354302
    assert out.figure_of_merit_tip.iloc[0] == pytest.approx(0.354302, abs=1e-6)
    assert np.isnan(out.figure_of_merit_tip.iloc[2]) and np.isnan(out.figure_of_merit.iloc[2])


def test_without_measured_amplitude_measured_columns_are_nan() -> None:
    out = add_fom_columns(_three_gaits().drop(columns="measured_stroke_amplitude_deg"))
    assert out.figure_of_merit_tip.isna().all()
    assert out.figure_of_merit_tip_commanded.notna().all()


def test_r_tip_source_order() -> None:
    assert r_tip_from() == (R_TIP_M, "default (root offset 0.03125 m + span 0.15 m)")
    assert r_tip_from(None, None, 0.2)[0] == 0.2
    assert r_tip_from({"fin": {"r_tip_m": 0.25}}, None, 0.2) == (0.25, "dataset (meta.json fin.r_tip_m)")
    g = pd.DataFrame({"r_tip_m": [0.3, 0.3]})
    assert r_tip_from({"fin": {"r_tip_m": 0.25}}, g, 0.2)[0] == 0.3
