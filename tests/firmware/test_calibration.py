"""Calibration of the simulated fin plant against the paper's envelope (DESIGN.md section 4).

Builds fin-calib, runs the 864-gait table forward and backward for the three materials, writes
firmware/build/calibration/<material>.csv plus summary.md, and checks the envelope. Thresholds come
from the paper; nothing here is fitted to the simulator's output.
"""

from __future__ import annotations

import csv
import math
import subprocess
from collections import defaultdict
from pathlib import Path

import pytest

from analysis.fom import figure_of_merit, tip_speed
from domain.materials import MATERIALS

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
OUT = FIRMWARE / "build" / "calibration"
TARGET_MAX_THRUST = {"rigid": 1.2, "pdms-1-10": 2.1, "pdms-1-20": 1.6}  # paper, N
TARGET_MAX_THRUST_2HZ_SPO0 = {"rigid": 1.1, "pdms-1-10": 1.6, "pdms-1-20": 1.5}  # paper section 4 (contours), N
Row = dict[str, float | str]


def _fom(row: Row) -> float:
    """Figure of merit eta = T v / P with v the mean tip speed from the MEASURED stroke amplitude (eq fom4).

    analysis.fom defines both (one definition for every user); a gait without positive power counts as 0.
    """
    v = tip_speed(float(row["stroke_amp_pot_deg"]), float(row["frequency_hz"]))
    eta = float(figure_of_merit(float(row["thrust_mean_n"]), float(row["power_mean_w"]), v))
    return 0.0 if math.isnan(eta) else eta


def _read(path: Path) -> list[Row]:
    """Reads a fin-calib CSV, converting numeric columns."""
    with path.open(newline="") as f:
        rows: list[Row] = []
        for r in csv.DictReader(f):
            rows.append({k: (v if k in ("material", "direction") else float(v)) for k, v in r.items()})
    return rows


@pytest.fixture(scope="module")
def tables() -> dict[str, list[Row]]:
    """Builds the harness and runs every material (forward + backward twins) once per test session."""
    subprocess.run(["make", "-C", str(FIRMWARE), "build/fin-calib"], check=True, capture_output=True)
    OUT.mkdir(parents=True, exist_ok=True)
    procs = {}
    for m in MATERIALS:
        cmd = [str(FIRMWARE / "build" / "fin-calib"), "--material", str(FIRMWARE / "sim" / "materials" / f"{m}.toml"),
               "--seed", "1", "--backward", "-o", str(OUT / f"{m}.csv")]
        procs[m] = subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)
    for m, p in procs.items():
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, f"fin-calib failed for {m}: {err}"
    data = {m: _read(OUT / f"{m}.csv") for m in MATERIALS}
    _write_summary(data)
    return data


def _fwd(rows: list[Row]) -> list[Row]:
    return [r for r in rows if r["direction"] == "forward"]


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs)


def _fom_by_freq(rows: list[Row]) -> dict[float, float]:
    """Mean figure of merit per commanded frequency over all forward gaits."""
    by: dict[float, list[float]] = defaultdict(list)
    for r in _fwd(rows):
        by[float(r["frequency_hz"])].append(_fom(r))
    return {f: _mean(v) for f, v in sorted(by.items())}


def _fom_by_offset(rows: list[Row]) -> dict[float, float]:
    """Mean figure of merit per commanded stroke-pitch offset over all forward gaits."""
    by: dict[float, list[float]] = defaultdict(list)
    for r in _fwd(rows):
        by[float(r["offset_deg"])].append(_fom(r))
    return {o: _mean(v) for o, v in sorted(by.items())}


def _max_thrust_2hz_spo0(rows: list[Row]) -> float:
    return max(float(r["thrust_mean_n"]) for r in _fwd(rows) if r["frequency_hz"] == 2 and r["offset_deg"] == 0)


def _write_summary(data: dict[str, list[Row]]) -> None:
    """Human-readable Markdown summary of the achieved values."""
    lines = ["# Simulated bench calibration (seed 1)", "",
             "| material | max T (N) | min T fwd (N) | max P (W) | mean P (W) | max FoM | mean FoM (T>0) | "
             "backward T range (N) | stroke achieved at 55 deg / 2 Hz |", "|---|---|---|---|---|---|---|---|---|"]
    for m, rows in data.items():
        fw = _fwd(rows)
        bw = [r for r in rows if r["direction"] == "backward"]
        pos = [_fom(r) for r in fw if float(r["thrust_mean_n"]) > 0]
        s55 = [float(r["stroke_amp_true_deg"]) for r in fw if r["stroke_cmd_deg"] == 55 and r["frequency_hz"] == 2]
        thrust = [float(r["thrust_mean_n"]) for r in fw]
        lines.append(
            f"| {m} | {max(thrust):.3f} | {min(thrust):.3f}"
            f" | {max(float(r['power_mean_w']) for r in fw):.2f} | {_mean([float(r['power_mean_w']) for r in fw]):.2f}"
            f" | {max(_fom(r) for r in fw):.3f} | {_mean(pos):.3f}"
            f" | {min(float(r['thrust_mean_n']) for r in bw):.3f} .. {max(float(r['thrust_mean_n']) for r in bw):.3f}"
            f" | {_mean(s55):.1f} |")
    lines += ["", "Mean FoM per frequency (forward gaits):", ""]
    for m, rows in data.items():
        lines.append(f"- {m}: " + ", ".join(f"{f:g} Hz {v:.3f}" for f, v in _fom_by_freq(rows).items()))
    lines += ["", "Mean FoM per stroke-pitch offset (forward gaits; SPO 0 = quarter-cycle pitch lead):", ""]
    for m, rows in data.items():
        lines.append(f"- {m}: " + ", ".join(f"{o:g} deg {v:.3f}" for o, v in _fom_by_offset(rows).items()))
    lines += ["", "Max mean thrust at 2 Hz, SPO 0 (paper ~1.1 / ~1.6 / ~1.5 N) and the most efficient gaits:", ""]
    for m, rows in data.items():
        top = sorted(_fwd(rows), key=_fom, reverse=True)[:3]
        gaits = "; ".join(f"stroke {r['stroke_cmd_deg']:g}, pitch {r['pitch_cmd_deg']:g}, {r['frequency_hz']:g} Hz, "
                          f"SPO {r['offset_deg']:g} (FoM {_fom(r):.3f})" for r in top)
        lines.append(f"- {m}: {_max_thrust_2hz_spo0(rows):.3f} N; best FoM: {gaits}")
    (OUT / "summary.md").write_text("\n".join(lines) + "\n")


def test_table_complete(tables: dict[str, list[Row]]) -> None:
    """Every material has all 864 gaits forward and backward."""
    for m, rows in tables.items():
        assert len(_fwd(rows)) == 864, m
        assert len(rows) == 1728, m


@pytest.mark.parametrize("material", MATERIALS)
def test_max_thrust_near_paper(tables: dict[str, list[Row]], material: str) -> None:
    """Max mean thrust over the 864 gaits within 15 % of the paper (1.2 / 2.1 / 1.6 N)."""
    t = max(float(r["thrust_mean_n"]) for r in _fwd(tables[material]))
    target = TARGET_MAX_THRUST[material]
    assert abs(t - target) <= 0.15 * target, f"{material}: max thrust {t:.3f} N vs paper {target} N"


def test_power_range(tables: dict[str, list[Row]]) -> None:
    """Mean power of every gait (both directions) lies within 0..9.5 W (paper: about 0-9.3 W)."""
    for m, rows in tables.items():
        p = [float(r["power_mean_w"]) for r in rows]
        assert min(p) >= 0.0 and max(p) <= 9.5, f"{m}: power {min(p):.2f}..{max(p):.2f} W"


@pytest.mark.xfail(strict=True, reason="known miss of the plant (firmware/sim/README.md, 'Misses'): the flexible "
                   "fins' larger forces load the servos slightly more; remove this marker when it passes")
def test_rigid_most_power_hungry(tables: dict[str, list[Row]]) -> None:
    """Rigid fin draws the highest mean power over the forward table (paper: rigid 7.6 W vs 7.1 W).

    "Most power-hungry" means the mean over the whole forward table: the paper's contours show the rigid fin
    drawing more at the same gaits ("consumes significantly more power", 7.6 W reached at many more gaits), not
    only a higher single maximum.
    """
    means = {m: _mean([float(r["power_mean_w"]) for r in _fwd(rows)]) for m, rows in tables.items()}
    assert means["rigid"] > max(means["pdms-1-10"], means["pdms-1-20"]), f"mean power {means}"


def test_pdms_1_10_best_figure_of_merit(tables: dict[str, list[Row]]) -> None:
    """Max figure of merit over gaits ranks PDMS 1:10 > PDMS 1:20 > rigid (paper section 4)."""
    best = {m: max(_fom(r) for r in _fwd(rows)) for m, rows in tables.items()}
    assert best["pdms-1-10"] > best["pdms-1-20"] > best["rigid"], f"max FoM {best}"


@pytest.mark.parametrize("material", MATERIALS)
def test_figure_of_merit_rises_with_frequency(tables: dict[str, list[Row]], material: str) -> None:
    """Mean FoM at the top frequency exceeds that at the lowest (paper: FoM rises with frequency)."""
    by = _fom_by_freq(tables[material])
    assert by[2.0] > by[0.75], f"{material}: mean FoM per frequency {by}"


@pytest.mark.parametrize("material", MATERIALS)
def test_figure_of_merit_better_at_negative_offset(tables: dict[str, list[Row]], material: str) -> None:
    """Mean FoM at SPO -22.5 deg exceeds that at +45 deg (paper: a more negative offset slightly improves the FoM)."""
    by = _fom_by_offset(tables[material])
    assert by[-22.5] > by[45.0], f"{material}: mean FoM per offset {by}"


def test_max_thrust_at_2hz_spo0_ranks_like_paper(tables: dict[str, list[Row]]) -> None:
    """Max thrust at 2 Hz, SPO 0 ranks PDMS 1:10 > PDMS 1:20 > rigid (paper: ~1.6 / ~1.5 / ~1.1 N)."""
    t = {m: _max_thrust_2hz_spo0(rows) for m, rows in tables.items()}
    assert t["pdms-1-10"] > t["pdms-1-20"] > t["rigid"], f"max thrust at 2 Hz SPO 0 {t}"


@pytest.mark.parametrize("material", MATERIALS)
def test_amplitude_short_outside_attainable_region(tables: dict[str, list[Row]], material: str) -> None:
    """Outside Eq. 1 the stroke falls short of command: 55 deg at 2 Hz reaches well under 55 (paper ~37)."""
    fw = _fwd(tables[material])
    s = [float(r["stroke_amp_true_deg"]) for r in fw if r["stroke_cmd_deg"] == 55 and r["frequency_hz"] == 2]
    assert _mean(s) < 0.9 * 55, f"{material}: 55 deg at 2 Hz achieved {_mean(s):.1f} deg"
    p = [float(r["pitch_amp_true_deg"]) for r in fw if r["pitch_cmd_deg"] == 55 and r["frequency_hz"] == 2]
    assert _mean(p) < 0.9 * 55, f"{material}: pitch 55 deg at 2 Hz achieved {_mean(p):.1f} deg (Eq. 1: < 23)"
    inside = [float(r["stroke_amp_true_deg"]) / float(r["stroke_cmd_deg"]) for r in fw
              if r["attainable_eq1"] == 1 and float(r["stroke_cmd_deg"]) >= 15]
    assert min(inside) > 0.9, f"{material}: attainable gait tracked at only {min(inside):.2f} of command"


@pytest.mark.parametrize("material", MATERIALS)
def test_backward_gaits_push_backward(tables: dict[str, list[Row]], material: str) -> None:
    """The backward twin of the best forward gait gives clearly negative thrust; the minimum is below -0.3 N."""
    rows = tables[material]
    fw = _fwd(rows)
    best = max(fw, key=lambda r: float(r["thrust_mean_n"]))
    twin = next(r for r in rows if r["direction"] == "backward" and r["index"] == best["index"])
    assert float(twin["thrust_mean_n"]) < -0.3, f"{material}: backward twin thrust {twin['thrust_mean_n']}"
    assert min(float(r["thrust_mean_n"]) for r in rows if r["direction"] == "backward") < -0.3
