"""Extraction against the plant's truth channel: recordings from the simulated bench through the real runner."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.dataset import extract_all, find_recordings
from domain.materials import MATERIALS
from tests.analysis.sim_campaign import campaign_text, run_campaign


@pytest.fixture(scope="module")
def extracted(tmp_path_factory, fin_sim):
    out = {}
    for material in MATERIALS:
        d = tmp_path_factory.mktemp(material) / "run"
        text = campaign_text(material, stroke=[15, 40], pitch=[25], freq=[1.0, 2.0], offset=[-22.5],
                             directions=("forward", "backward"))
        rows, report = extract_all(find_recordings([run_campaign(d, text)]), workers=1)
        assert not report.skipped
        out[material] = [r.gait for r in rows]
    return out


@pytest.mark.parametrize("material", MATERIALS)
def test_thrust_and_power_agree_with_truth_within_noise(extracted, material):
    gaits = extracted[material]
    assert len(gaits) == 8
    for g in gaits:
        # the standard error of a mean over the used cycles, plus the load cell's and ADC's floor
        se_t = g["thrust_std_n"] / np.sqrt(g["cycles_used"]) + 0.005
        se_p = g["power_std_w"] / np.sqrt(g["cycles_used"]) + 0.02
        assert abs(g["thrust_n"] - g["truth_thrust_n"]) < 4 * se_t, g["gait_id"]
        assert abs(g["power_w"] - g["truth_power_w"]) < 4 * se_p + 0.01 * g["truth_power_w"], g["gait_id"]


def test_backward_twins_push_backwards(extracted):
    for material, gaits in extracted.items():
        by_id = {g["gait_id"]: g for g in gaits}
        for gid, g in by_id.items():
            if gid.endswith("_fwd") and g["truth_thrust_n"] > 0.1:
                twin = by_id[gid.replace("_fwd", "_bwd").replace(gid[:5], f"g{int(gid[1:5]) + 1:04d}")]
                assert twin["thrust_n"] < 0, (material, gid)
