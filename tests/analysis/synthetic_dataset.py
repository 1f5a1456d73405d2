"""Writes a small DATASET directory in the documented format from a known analytic fin with a known noise floor.

The function is smooth and physically shaped (thrust ~ (f Phi)^2 sin(2 Theta) with servo saturation beyond Eq. 1,
better at negative offset, backward gaits push backwards; power rises with f, amplitudes and saturation), so tests
can assert that models learn it and that their errors approach the cycle-to-cycle noise, which is known here.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from analysis.kinematics import commanded_angles, pitch_phase_deg
from domain.attainable import attainable, limits
from domain.gait import GAIT_COLUMNS, Gait
from domain.tables import paper_table

#: per material: thrust gain, backward-thrust ratio, power gain (calibrated loosely to DESIGN.md section 4)
MATERIALS = {"rigid": (0.55, 0.75, 1.25), "pdms-1-10": (0.95, 0.35, 1.05), "pdms-1-20": (0.75, 0.45, 1.1)}
USED_CYCLES = (3, 4, 5, 6, 7)  # the middle five of ten, 1-based
N_CYCLES = 10


@dataclass(frozen=True)
class Truth:
    """Noise-free cycle means and the true cycle-to-cycle standard deviations of a set of gaits."""

    thrust_n: np.ndarray
    power_w: np.ndarray
    thrust_sigma_n: np.ndarray
    power_sigma_w: np.ndarray
    stroke_achieved_deg: np.ndarray
    pitch_achieved_deg: np.ndarray


def _softmin(a: np.ndarray, b: np.ndarray, s: float = 3.0) -> np.ndarray:
    return -s * np.logaddexp(-a / s, -b / s)


def _softplus(x: np.ndarray, s: float = 3.0) -> np.ndarray:
    return s * np.logaddexp(0.0, x / s)


def truth(gaits: pd.DataFrame, material: str) -> Truth:
    """The analytic fin: cycle-mean thrust (N) and power (W), their noise, and the achieved amplitudes."""
    k_t, back, k_p = MATERIALS[material]
    f = gaits.frequency_hz.to_numpy(float)
    stroke = gaits.stroke_amplitude_deg.to_numpy(float)
    pitch = gaits.pitch_amplitude_deg.to_numpy(float)
    offset = gaits.stroke_pitch_offset_deg.to_numpy(float)
    backward = gaits.direction.to_numpy(float)
    s_max, p_max = limits(f)
    s_a = np.maximum(_softmin(stroke, s_max) * stroke / np.maximum(stroke, 1e-9), 0.0)
    p_a = np.maximum(_softmin(pitch, p_max) * pitch / np.maximum(pitch, 1e-9), 0.0)
    u = f * np.radians(s_a)
    shape = np.sin(np.clip(2.3 * np.radians(p_a), 0.0, np.pi)) + 0.08 * np.sin(np.radians(p_a))
    phase = 1.0 + 0.12 * np.cos(2.0 * np.radians(offset + 22.5))
    forward = k_t * u**2 * shape * phase
    thrust = np.where(backward > 0, -back * forward * (1.0 + 0.1 * np.sin(np.radians(offset))), forward)
    pitch_rate = f * np.radians(p_a)
    saturation = 0.035 * f * (_softplus(stroke - s_max) + _softplus(pitch - p_max))
    power = 0.12 + k_p * (1.7 * u**2.2 + 0.8 * pitch_rate**2 + 0.25 * u * pitch_rate) + saturation
    power = power * (1.0 + 0.04 * backward)
    jitter = np.exp(-(f - 0.75) / 0.3) * np.exp(-stroke / 15.0)
    thrust_sigma = 0.006 + 0.002 * np.abs(thrust) + 0.02 * jitter
    power_sigma = 0.02 + 0.004 * power + 0.05 * jitter
    return Truth(thrust, power, thrust_sigma, power_sigma, s_a, p_a)


def _gait_id(i: int, row: pd.Series) -> str:
    return Gait.from_dict(row).gait_id(i)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_synthetic_dataset(
    out: Path,
    material: str = "pdms-1-10",
    seed: int = 0,
    directions: tuple[int, ...] = (0, 1),
    bins: int = 50,
    gaits: pd.DataFrame | None = None,
) -> Path:
    """Write DATASET/{gaits,cycles,histories}.parquet and meta.json for one material; returns `out`.

    `gaits` (GAIT_COLUMNS) defaults to the paper's table for the given directions (864 per direction).
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    g = (paper_table(directions) if gaits is None else gaits[list(GAIT_COLUMNS)]).reset_index(drop=True)
    n = len(g)
    tr = truth(g, material)
    ids = [_gait_id(i, row) for i, row in g.iterrows()]
    cyc_t = tr.thrust_n[:, None] + tr.thrust_sigma_n[:, None] * rng.standard_normal((n, N_CYCLES))
    cyc_p = tr.power_w[:, None] + tr.power_sigma_w[:, None] * rng.standard_normal((n, N_CYCLES))
    used = np.array([c + 1 in USED_CYCLES for c in range(N_CYCLES)])
    phase = (np.arange(bins) + 0.5) / bins
    delta = np.radians(pitch_phase_deg(g.stroke_pitch_offset_deg.to_numpy(), g.direction.to_numpy()))
    lag = 0.05 * g.frequency_hz.to_numpy()  # the servos trail the command a little
    w = 2 * np.pi * phase[None, :]
    stroke_h, pitch_h = commanded_angles(tr.stroke_achieved_deg[:, None], tr.pitch_achieved_deg[:, None],
                                         g.stroke_pitch_offset_deg.to_numpy()[:, None], g.direction.to_numpy()[:, None],
                                         phase[None, :] - lag[:, None] / (2 * np.pi))
    wave_t = (0.7 * np.abs(tr.thrust_n) + 0.02)[:, None] * np.sin(2 * w + delta[:, None])
    wave_p = 0.5 * np.cos(2 * w - lag[:, None])

    hist_rows, cycle_rows = [], []
    per_cycle_t, per_cycle_p = [], []
    for c in range(N_CYCLES):
        bin_noise = rng.standard_normal((n, bins))
        bin_noise -= bin_noise.mean(axis=1, keepdims=True)  # cycle mean stays the cycle value
        t_c = cyc_t[:, c : c + 1] + wave_t + 0.5 * tr.thrust_sigma_n[:, None] * bin_noise
        p_c = cyc_p[:, c : c + 1] * (1.0 + wave_p) + 0.5 * tr.power_sigma_w[:, None] * bin_noise
        per_cycle_t.append(t_c)
        per_cycle_p.append(p_c)
        hist_rows.append((c + 1, t_c, p_c))
        cycle_rows.append(pd.DataFrame({
            "gait_id": ids, "cycle": c + 1, "used": bool(used[c]), "thrust_n": cyc_t[:, c], "power_w": cyc_p[:, c],
        }))
    mean_t = np.mean([per_cycle_t[c] for c in range(N_CYCLES) if used[c]], axis=0)
    mean_p = np.mean([per_cycle_p[c] for c in range(N_CYCLES) if used[c]], axis=0)
    hist_rows.append((-1, mean_t, mean_p))
    hist = pd.concat([
        pd.DataFrame({
            "gait_id": np.repeat(ids, bins), "cycle": np.int32(cyc), "bin": np.tile(np.arange(bins, dtype=np.int32), n),
            "phase": np.tile(phase, n), "stroke_deg": stroke_h.ravel(), "pitch_deg": pitch_h.ravel(),
            "thrust_n": t.ravel(), "power_w": p.ravel(),
        })
        for cyc, t, p in hist_rows
    ], ignore_index=True)

    ut, up = cyc_t[:, used], cyc_p[:, used]
    table = g.copy()
    table.insert(0, "gait_id", ids)
    table.insert(0, "fin_id", "fin-syn")
    table.insert(0, "material", material)
    table.insert(0, "campaign_id", f"synthetic-{material}")
    table["direction"] = table["direction"].astype("int8")
    table["attainable"] = attainable(g.frequency_hz, g.stroke_amplitude_deg, g.pitch_amplitude_deg)
    table["measured_stroke_amplitude_deg"] = tr.stroke_achieved_deg
    table["measured_pitch_amplitude_deg"] = tr.pitch_achieved_deg
    table["measured_phase_offset_deg"] = g.stroke_pitch_offset_deg.to_numpy()  # same convention as commanded
    table["thrust_n"] = ut.mean(axis=1)
    table["lift_n"] = 0.1 * table["thrust_n"]
    table["side_n"] = 0.0
    table["stroke_current_a"] = up.mean(axis=1) * 0.7 / 4.98
    table["pitch_current_a"] = up.mean(axis=1) * 0.3 / 4.98
    table["power_w"] = up.mean(axis=1)
    table["thrust_std_n"] = ut.std(axis=1, ddof=1)
    table["lift_std_n"] = 0.1 * table["thrust_std_n"]
    table["side_std_n"] = 0.0
    table["power_std_w"] = up.std(axis=1, ddof=1)
    table["cycles_used"] = int(used.sum())
    table["flag_unattainable"] = ~table["attainable"]
    table["flags"] = np.where(table["flag_unattainable"], "unattainable", "")
    table["truth_thrust_n"] = tr.thrust_n
    table["truth_power_w"] = tr.power_w

    table.to_parquet(out / "gaits.parquet", index=False)
    pd.concat(cycle_rows, ignore_index=True).to_parquet(out / "cycles.parquet", index=False)
    hist.insert(0, "material", material)
    hist.insert(0, "campaign_id", f"synthetic-{material}")
    hist.to_parquet(out / "histories.parquet", index=False)
    meta = {
        "format_version": 1,
        "software_version": "synthetic",
        "settings": {"cycles": N_CYCLES, "cycles_used": list(USED_CYCLES), "bins": bins, "seed": seed},
        "sources": {},
        "tables": {name: _sha256(out / f"{name}.parquet") for name in ("gaits", "cycles", "histories")},
        "flags": ["unattainable"],
        "synthetic": {"material": material, "note": "tests/analysis/synthetic_dataset.py analytic fin"},
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=2))
    return out
