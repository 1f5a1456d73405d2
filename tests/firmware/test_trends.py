"""Published trends the simulated plant must show, each with its source and tolerance (fin-calib on gait subsets).

fin-calib is the plant without the bench (the device's controller, no pty). Each fin runs once per session: the
2 Hz plane at every offset, the SPO -22.5 plane at every frequency (together they hold the table's best-FoM gaits),
two ladders and a stroke-pitch phase sweep: ~340 gaits per fin, a few seconds. The whole-table checks are in
test_calibration.py; the table of claims is firmware/sim/calibration/fidelity.py. A trend the plant misses is a
strict xfail whose message prints the measured number; when the plant learns it the xfail fails: remove the mark.
"""

from __future__ import annotations

import csv
import subprocess
import warnings
from collections import defaultdict
from pathlib import Path

import pytest

from domain.materials import MATERIALS

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
FIN_CALIB = FIRMWARE / "build" / "fin-calib"
STROKES = (0.0, 15.0, 25.0, 32.5, 40.0, 55.0)  # the paper's Table "Gait Combinations" (fin_calib_main.c)
FREQS = (0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
OFFSETS = (-22.5, 0.0, 22.5, 45.0)
PHASE_SPO = [-67.5 + 11.25 * k for k in range(12)]  # pitch lead 22.5 .. 146.25 deg (lead = 90 + SPO)
PHASE_GAIT = (32.5, 25.0, 1.0)  # stroke, pitch, Hz: inside Eq. 1, mid-table
PAPER_MAX_POWER = {"rigid": 7.6, "pdms-1-10": 7.1, "pdms-1-20": 7.1}  # W, paper section 4.3
DESIGN_HINGE_HZ = {"pdms-1-10": 4.0, "pdms-1-20": 2.5}  # DESIGN.md section 4
Row = dict[str, float | str]


class TrendMiss(UserWarning):
    """A published trend the plant misses: the warnings summary prints the measured number (xfails hide it)."""


def expect(ok: bool, message: str) -> None:
    """Asserts `ok`; a miss is also warned, so `make test` prints the number beside the strict xfail."""
    if not ok:
        warnings.warn(message, TrendMiss, stacklevel=2)
    assert ok, message


def _index(s: int, p: int, f: int, o: int) -> int:
    """Gait index in fin-calib's table order (stroke-major, then pitch, frequency, offset)."""
    return s * 144 + p * 24 + f * 4 + o


def subset() -> list[int]:
    """The 2 Hz plane (every offset), the SPO -22.5 plane (every frequency) and the two ladders."""
    idx = {_index(s, p, 5, o) for s in range(6) for p in range(6) for o in range(4)}
    idx |= {_index(s, p, f, 0) for s in range(6) for p in range(6) for f in range(6)}
    idx |= {_index(2, 1, f, 1) for f in range(6)}           # frequency ladder: stroke 25, pitch 15, SPO 0
    idx |= {_index(s, 2, 1, 1) for s in range(6)}           # stroke ladder: pitch 25, 1 Hz, SPO 0
    return sorted(idx)


def _read(path: Path) -> list[Row]:
    with path.open(newline="") as f:
        return [{k: (v if k in ("material", "direction") else float(v)) for k, v in r.items()}
                for r in csv.DictReader(f)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, object]]:
    """Per fin: the table subset, the phase sweep and the hinge's natural frequency (fin-calib, seed 1)."""
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/fin-calib"], check=True, capture_output=True)
    out = tmp_path_factory.mktemp("trends")
    idx = ",".join(str(i) for i in subset())
    procs = []
    for m in MATERIALS:
        mat = str(FIRMWARE / "sim" / "materials" / f"{m}.toml")
        phase = [a for o in PHASE_SPO for a in ("--gait", f"{PHASE_GAIT[0]},{PHASE_GAIT[1]},{PHASE_GAIT[2]},{o}")]
        procs.append((m, "table", subprocess.Popen([str(FIN_CALIB), "--material", mat, "--index", idx, "-o",
                                                    str(out / f"{m}-table.csv")], stderr=subprocess.PIPE, text=True)))
        procs.append((m, "phase", subprocess.Popen([str(FIN_CALIB), "--material", mat, *phase, "-o",
                                                    str(out / f"{m}-phase.csv")], stderr=subprocess.PIPE, text=True)))
    data: dict[str, dict[str, object]] = defaultdict(dict)
    for m, kind, p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, f"fin-calib failed for {m} ({kind}): {err}"
        data[m][kind] = _read(out / f"{m}-{kind}.csv")
    for m in MATERIALS:
        mat = str(FIRMWARE / "sim" / "materials" / f"{m}.toml")
        hz = subprocess.run([str(FIN_CALIB), "--material", mat, "--hinge-hz"], check=True, capture_output=True,
                            text=True).stdout
        data[m]["hinge_hz"] = float(hz.split()[-1])
    return data


def _rows(runs: dict, m: str, **match: float) -> list[Row]:
    return [r for r in runs[m]["table"] if all(float(r[k]) == v for k, v in match.items())]


def _peak_lead_deg(rows: list[Row]) -> float:
    """Pitch lead (deg) of the thrust maximum of the phase sweep, refined by a parabola through its neighbours."""
    t = [float(r["thrust_mean_n"]) for r in rows]
    k = max(range(len(t)), key=t.__getitem__)
    lead = 90.0 + float(rows[k]["offset_deg"])
    if 0 < k < len(t) - 1:
        den = t[k - 1] - 2 * t[k] + t[k + 1]
        if den < 0:
            lead += 11.25 * 0.5 * (t[k - 1] - t[k + 1]) / den
    return lead


# Read, Hover & Triantafyllou 2003 (J. Fluids Struct. 17, heaving and pitching foils): thrust peaks with pitch
# leading heave by ~90-100 deg. Tolerance: the peak's lead within 75-115 deg (the band widened by 15 deg: the
# sweep steps by 11.25 deg and a stroke-rotating fin is not a 2-D heaving foil).
PHASE_XFAIL = {"rigid": "rigid thrust peaks at ~60 deg lead: the rotational force favours advanced rotation"}


@pytest.mark.parametrize("material", [pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=PHASE_XFAIL[m]))
                                      if m in PHASE_XFAIL else m for m in MATERIALS])
def test_thrust_peaks_near_quarter_cycle_phase(runs: dict, material: str) -> None:
    """Mean thrust over the stroke-pitch phase sweep peaks at a pitch lead of 75-115 deg."""
    lead = _peak_lead_deg(runs[material]["phase"])
    expect(75.0 <= lead <= 115.0, f"{material}: thrust peaks at a pitch lead of {lead:.1f} deg (Read et al.: 90-100)")


# Thrust of a flapping foil scales with the square of the flapping velocity (quasi-steady, Sane & Dickinson 2002;
# the paper's contours grow with stroke amplitude and frequency). Tolerance: strictly increasing along each ladder,
# every step by more than the cycle-to-cycle noise (0.005 N), inside Eq. 1.
@pytest.mark.parametrize("material", MATERIALS)
def test_thrust_grows_with_frequency(runs: dict, material: str) -> None:
    """Stroke 25, pitch 15, SPO 0: mean thrust rises with each frequency step (all inside Eq. 1)."""
    rows = sorted(_rows(runs, material, stroke_cmd_deg=25.0, pitch_cmd_deg=15.0, offset_deg=0.0),
                  key=lambda r: float(r["frequency_hz"]))
    t = [float(r["thrust_mean_n"]) for r in rows]
    rising = all(t[k + 1] - t[k] > 0.005 for k in range(len(t) - 1))
    expect(len(t) == 6 and rising, f"{material}: thrust per frequency (N) {t}")


@pytest.mark.parametrize("material", MATERIALS)
def test_thrust_grows_with_stroke_amplitude(runs: dict, material: str) -> None:
    """Pitch 25, 1 Hz, SPO 0: mean thrust rises with each stroke amplitude step (0 .. 55 deg)."""
    rows = sorted(_rows(runs, material, pitch_cmd_deg=25.0, frequency_hz=1.0, offset_deg=0.0),
                  key=lambda r: float(r["stroke_cmd_deg"]))
    t = [float(r["thrust_mean_n"]) for r in rows]
    rising = all(t[k + 1] - t[k] > 0.005 for k in range(len(t) - 1))
    expect(len(t) == 6 and rising, f"{material}: thrust per stroke amplitude (N) {t}")


# Paper section 4.3 (Fig. "Thrust, power, and figure of merit contours", 2 Hz, SPO 0): "the rigid fin consumes
# significantly more power", 7.6 W for any gait above 40 deg stroke against 7.1 W for the PDMS fins. Tolerance: the
# rigid fin's mean power over that plane above each flexible fin's (strict), and each fin's max power over the
# subset within 10 % of the paper's.
@pytest.mark.xfail(strict=True, reason="servo losses dominate and the flexible fins load the stroke more "
                   "(firmware/sim/README.md, fidelity table)")
def test_rigid_most_power_hungry_at_2hz_spo0(runs: dict) -> None:
    """Mean power over the 2 Hz, SPO 0 plane: rigid > PDMS 1:10 and rigid > PDMS 1:20."""
    mean = {m: sum(float(r["power_mean_w"]) for r in _rows(runs, m, frequency_hz=2.0, offset_deg=0.0)) / 36
            for m in MATERIALS}
    expect(mean["rigid"] > max(mean["pdms-1-10"], mean["pdms-1-20"]),
           "mean power at 2 Hz SPO 0 (W): " + ", ".join(f"{m} {v:.3f}" for m, v in mean.items()))


MAX_POWER_XFAIL = {"rigid": "rigid tops out ~15 % under 7.6 W (fidelity table, power row)"}


@pytest.mark.parametrize("material", [pytest.param(m, marks=pytest.mark.xfail(strict=True,
                                                                             reason=MAX_POWER_XFAIL[m]))
                                      if m in MAX_POWER_XFAIL else m for m in MATERIALS])
def test_max_power_near_paper(runs: dict, material: str) -> None:
    """Max mean power over the subset within 10 % of the paper (7.6 / 7.1 / 7.1 W), every gait within 0..9.3 W."""
    p = [float(r["power_mean_w"]) for r in runs[material]["table"]]
    target = PAPER_MAX_POWER[material]
    assert min(p) >= 0.0 and max(p) <= 9.3, f"{material}: power {min(p):.2f}..{max(p):.2f} W (paper 0-9.3 W)"
    expect(abs(max(p) - target) <= 0.1 * target, f"{material}: max power {max(p):.2f} W vs paper {target} W")


# Paper sections 4.3 and 6: the most efficient gaits are stroke 40-55, pitch 20-35 deg at 2 Hz and SPO -22.5
# (commanded values). Tolerance: the best-FoM gait of the subset (which holds the table's best) inside that band.
@pytest.mark.xfail(strict=True, reason="the plant's best-FoM gaits sit at 1.25-1.5 Hz: high-stroke gaits saturate "
                   "at 2 Hz and the inertia's I^2 R loss grows faster than thrust x tip speed")
@pytest.mark.parametrize("material", MATERIALS)
def test_best_fom_gait_in_paper_band(runs: dict, material: str) -> None:
    """The most efficient gait has stroke 40-55, pitch 20-35, 2 Hz, SPO -22.5 (eq fom4, pot-measured stroke)."""
    b = max(runs[material]["table"], key=lambda r: float(r["fom"]))
    gait = (float(b["stroke_cmd_deg"]), float(b["pitch_cmd_deg"]), float(b["frequency_hz"]), float(b["offset_deg"]))
    ok = 40 <= gait[0] <= 55 and 20 <= gait[1] <= 35 and gait[2] == 2.0 and gait[3] == -22.5
    expect(ok, f"{material}: best FoM {float(b['fom']):.3f} at stroke/pitch/Hz/SPO {gait}")


# Paper section 4.3 (Fig. "spo"): "a more negative offset will slightly improve the FOM" for every fin. Tolerance:
# over the 2 Hz plane the mean FoM is highest at the most negative offset, -22.5 deg.
SPO_XFAIL = {m: "the flexible fins' mean FoM peaks at SPO 0 (fidelity table, best-gait row)"
             for m in ("pdms-1-10", "pdms-1-20")}


@pytest.mark.parametrize("material", [pytest.param(m, marks=pytest.mark.xfail(strict=True, reason=SPO_XFAIL[m]))
                                      if m in SPO_XFAIL else m for m in MATERIALS])
def test_fom_best_at_most_negative_offset(runs: dict, material: str) -> None:
    """Mean FoM over the 2 Hz plane per offset peaks at -22.5 deg."""
    by = {o: sum(float(r["fom"]) for r in _rows(runs, material, frequency_hz=2.0, offset_deg=o)) / 36
          for o in OFFSETS}
    expect(max(by, key=by.__getitem__) == -22.5,
           f"{material}: mean FoM at 2 Hz per SPO " + ", ".join(f"{o:g}: {v:.4f}" for o, v in by.items()))


# DESIGN.md section 4: hinge natural frequency in water ~4 Hz (PDMS 1:10, 850 kPa) and ~2.5 Hz (PDMS 1:20, 310 kPa).
# Tolerance: within 30 %.
@pytest.mark.xfail(strict=True, reason="hinge G calibrated for max thrust gives ~9 / ~5.4 Hz (firmware/sim/README.md)")
@pytest.mark.parametrize("material", sorted(DESIGN_HINGE_HZ))
def test_hinge_natural_frequency_near_design(runs: dict, material: str) -> None:
    """The hinge's natural frequency in water within 30 % of DESIGN's value."""
    hz, target = float(runs[material]["hinge_hz"]), DESIGN_HINGE_HZ[material]
    expect(abs(hz - target) <= 0.3 * target, f"{material}: hinge natural frequency {hz:.2f} Hz vs ~{target} Hz")


def test_rigid_fin_has_no_hinge(runs: dict) -> None:
    """Nylon (~1 GPa) is effectively rigid: the plant gives it no hinge (natural frequency reported as 0)."""
    assert float(runs["rigid"]["hinge_hz"]) == 0.0
