"""Regenerates the simulated bench's fidelity table (claims, paper, finbench, status) in firmware/sim/README.md.

    python firmware/sim/calibration/fidelity.py              # build fin-calib, run 864 gaits x 2 per fin, rewrite
    python firmware/sim/calibration/fidelity.py --print      # print the table, leave the README alone
    python firmware/sim/calibration/fidelity.py --csv-dir D  # reduce existing fin-calib CSVs (D/<material>.csv)
    python firmware/sim/calibration/fidelity.py --set k3d=0.7 --set ...   # a candidate plant's table (printed only)
    make -C firmware fidelity                                # the same as the first line

fin-calib is the plant without the bench (the device's controller, no pty, no recorder), seed 1, every gait of the
paper's table forward and backward. Only the standard library: the script runs before the venv exists. Each row's
tolerance is written beside its test in tests/firmware/test_trends.py and test_calibration.py; the headline row
needs trained models and is copied from docs/inverse.md, not recomputed here.
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
from collections import defaultdict
from pathlib import Path

SIM = Path(__file__).resolve().parents[1]
FIRMWARE = SIM.parent
README = SIM / "README.md"
FIN_CALIB = FIRMWARE / "build" / "fin-calib"
MATERIALS = ("rigid", "pdms-1-10", "pdms-1-20")
BEGIN, END = "<!-- fidelity:begin (firmware/sim/calibration/fidelity.py) -->", "<!-- fidelity:end -->"
PAPER_MAX_THRUST = {"rigid": 1.2, "pdms-1-10": 2.1, "pdms-1-20": 1.6}   # N, paper section 4.3
PAPER_MAX_POWER = {"rigid": 7.6, "pdms-1-10": 7.1, "pdms-1-20": 7.1}    # W, paper section 4.3
PAPER_POWER_TOP = 9.3                                                   # W, paper section 3 ("0 to 9.3 W")
DESIGN_HINGE_HZ = {"pdms-1-10": 4.0, "pdms-1-20": 2.5}                  # DESIGN.md 4
THRUST_TOL, POWER_TOL, HINGE_TOL = 0.15, 0.10, 0.30                     # relative tolerances (test_trends.py)
LEAN_N = 0.02  # N: a mean forward-backward thrust difference above this is a fore-aft asymmetry, not noise
BACKWARD_N = -0.3  # N: each fin's backward gaits must reach below this (test_calibration.py, backward gaits)
HEADLINE = ("headline power saving ((0.8, 0, 0.2) vs (1, 0, 0), bench)", "4.2 -> 1.5 W (64 %)",
            "2.84 -> 2.05 / 2.17 -> 1.47 / 2.09 -> 1.38 W (28 / 32 / 34 %): copied from docs/inverse.md "
            "(needs trained models; not rerun by this script)", "half")
Row = dict[str, float | str]


def run_calib(out: Path, materials: tuple[str, ...] = MATERIALS, limit: int | None = None,
              sets: tuple[str, ...] = ()) -> None:
    """Builds fin-calib and runs each material (forward + backward twins) into out/<material>.csv, in parallel;
    `sets` are fin-calib --set overrides (key=value) for every material."""
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/fin-calib"], check=True)
    out.mkdir(parents=True, exist_ok=True)
    procs = []
    for m in materials:
        cmd = [str(FIN_CALIB), "--material", str(SIM / "materials" / f"{m}.toml"), "--seed", "1", "--backward",
               "-o", str(out / f"{m}.csv")] + (["--limit", str(limit)] if limit else [])
        cmd += [a for kv in sets for a in ("--set", kv)]
        procs.append((m, subprocess.Popen(cmd, stderr=subprocess.PIPE, text=True)))
    for m, p in procs:
        _, err = p.communicate()
        if p.returncode != 0:
            raise SystemExit(f"fidelity: fin-calib failed for {m}: {err.strip()}")


def hinge_hz(material: str, sets: tuple[str, ...] = ()) -> float:
    """The hinge's natural frequency in water as the plant computes it (fin-calib --hinge-hz; 0 when rigid)."""
    cmd = [str(FIN_CALIB), "--material", str(SIM / "materials" / f"{material}.toml"), "--hinge-hz"]
    out = subprocess.run(cmd + [a for kv in sets for a in ("--set", kv)], check=True, capture_output=True,
                         text=True).stdout
    return float(out.split()[-1])


def read_rows(path: Path) -> list[Row]:
    """One fin-calib CSV with its numeric columns as floats."""
    with path.open(newline="") as f:
        return [{k: (v if k in ("material", "direction") else float(v)) for k, v in r.items()}
                for r in csv.DictReader(f)]


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs)


def _fwd(rows: list[Row]) -> list[Row]:
    return [r for r in rows if r["direction"] == "forward"]


def fom_by(rows: list[Row], key: str) -> dict[float, float]:
    """Mean figure of merit (eq fom4, pot-measured stroke) of the forward gaits per value of `key`."""
    by: dict[float, list[float]] = defaultdict(list)
    for r in _fwd(rows):
        by[float(r[key])].append(float(r["fom"]))
    return {k: _mean(v) for k, v in sorted(by.items())}


def best_gait(rows: list[Row]) -> Row:
    """The forward gait with the highest figure of merit."""
    return max(_fwd(rows), key=lambda r: float(r["fom"]))


def in_paper_band(r: Row) -> bool:
    """Paper section 4.3 / 6: most efficient gaits at stroke 40-55, pitch 20-35, 2 Hz, SPO -22.5 (commanded)."""
    return (40 <= float(r["stroke_cmd_deg"]) <= 55 and 20 <= float(r["pitch_cmd_deg"]) <= 35
            and float(r["frequency_hz"]) == 2.0 and float(r["offset_deg"]) == -22.5)


def backward_lean(rows: list[Row]) -> tuple[float, float]:
    """Mean and largest |T_forward + T_backward| over the twins, N (both ~0, noise aside, for a mirrored plant)."""
    fw = {int(r["index"]): float(r["thrust_mean_n"]) for r in rows if r["direction"] == "forward"}
    bw = {int(r["index"]): float(r["thrust_mean_n"]) for r in rows if r["direction"] == "backward"}
    sums = [fw[i] + bw[i] for i in fw if i in bw]
    return _mean(sums), max(abs(x) for x in sums)


def table(data: dict[str, list[Row]], hinge: dict[str, float]) -> list[tuple[str, str, str, str]]:
    """The fidelity rows (claim, paper, finbench, status) from each material's fin-calib rows."""
    ms = list(data)
    rows: list[tuple[str, str, str, str]] = []
    tmax = {m: max(float(r["thrust_mean_n"]) for r in _fwd(data[m])) for m in ms}
    ok = all(abs(tmax[m] - PAPER_MAX_THRUST[m]) <= THRUST_TOL * PAPER_MAX_THRUST[m] for m in ms)
    rows.append(("max mean thrust rigid / PDMS 1:10 / PDMS 1:20",
                 " / ".join(f"{PAPER_MAX_THRUST[m]:g}" for m in ms) + " N",
                 " / ".join(f"{tmax[m]:.3f}" for m in ms) + " N", "holds" if ok else f"misses (> {THRUST_TOL:.0%})"))
    fmax = {m: float(best_gait(data[m])["fom"]) for m in ms}
    ok = fmax["pdms-1-10"] > fmax["pdms-1-20"] > fmax["rigid"]
    rows.append(("FoM ranking (max over gaits)", "1:10 > 1:20 > rigid",
                 f"{fmax['pdms-1-10']:.3f} > {fmax['pdms-1-20']:.3f} > {fmax['rigid']:.3f}" if ok else
                 ", ".join(f"{m} {fmax[m]:.3f}" for m in ms), "holds" if ok else "misses"))
    pw = {m: [float(r["power_mean_w"]) for r in data[m]] for m in ms}
    pmax = {m: max(float(r["power_mean_w"]) for r in _fwd(data[m])) for m in ms}
    lo, hi = min(min(v) for v in pw.values()), max(max(v) for v in pw.values())
    near = all(abs(pmax[m] - PAPER_MAX_POWER[m]) <= POWER_TOL * PAPER_MAX_POWER[m] for m in ms)
    inside = lo >= 0.0 and hi <= PAPER_POWER_TOP * 1.02
    short = max((PAPER_MAX_POWER[m] - pmax[m]) / PAPER_MAX_POWER[m] for m in ms)
    rows.append(("power range; max per fin", f"0-{PAPER_POWER_TOP} W; rigid 7.6, flexible 7.1 W",
                 f"{lo:.2f}-{hi:.2f} W; max " + " / ".join(f"{pmax[m]:.2f}" for m in ms)
                 + " W; mean " + " / ".join(f"{_mean(pw[m]):.2f}" for m in ms) + " W",
                 "holds" if near and inside else (f"top end {short:.0%} short" if short > 0 and inside
                                                  else f"misses (max {hi:.2f} W)")))
    pmean = {m: _mean([float(r["power_mean_w"]) for r in _fwd(data[m])]) for m in ms}
    ok = pmean["rigid"] > max(pmean["pdms-1-10"], pmean["pdms-1-20"])
    rows.append(("rigid the most power-hungry (mean over the forward table)", "yes (7.6 vs 7.1 W)",
                 ("yes" if ok else "no") + ": mean " + " / ".join(f"{pmean[m]:.3f}" for m in ms)
                 + " W, max " + " / ".join(f"{pmax[m]:.2f}" for m in ms) + " W", "holds" if ok else "misses"))
    best = {m: best_gait(data[m]) for m in ms}
    spo = {m: fom_by(data[m], "offset_deg") for m in ms}
    checks = [all(in_paper_band(best[m]) for m in ms),
              all(float(best[m]["offset_deg"]) == -22.5 for m in ms),
              all(max(spo[m], key=lambda k: spo[m][k]) == -22.5 for m in ms)]
    desc = "; ".join(f"{m} {best[m]['stroke_cmd_deg']:g}/{best[m]['pitch_cmd_deg']:g} at "
                     f"{best[m]['frequency_hz']:g} Hz SPO {best[m]['offset_deg']:g}" for m in ms)
    desc += "; mean FoM by SPO peaks at " + " / ".join(f"{max(spo[m], key=lambda k: spo[m][k]):g}" for m in ms)
    rows.append(("best gait (max FoM); mean FoM by offset", "stroke 40-55, pitch 20-35, 2 Hz, SPO -22.5; "
                 "more negative SPO slightly better", desc,
                 "holds" if all(checks) else ("partial" if any(checks) else "misses")))
    rows.append(HEADLINE)
    lean = {m: backward_lean(data[m]) for m in ms}
    bmin = {m: min(float(r["thrust_mean_n"]) for r in data[m] if r["direction"] == "backward") for m in ms}
    rows.append(("backward gaits", "the paper's range spans negative thrust (-1.1 .. 1.1 N)",
                 "min " + " / ".join(f"{bmin[m]:.2f}" for m in ms) + " N; T_fwd + T_bwd over the twins: mean "
                 + " / ".join(f"{lean[m][0]:+.3f}" for m in ms) + " N, largest "
                 + " / ".join(f"{lean[m][1]:.3f}" for m in ms) + " N",
                 ("holds (negative)" if all(v < BACKWARD_N for v in bmin.values()) else
                  "misses: " + ", ".join(m for m in ms if bmin[m] >= BACKWARD_N) + f" not below {BACKWARD_N} N")
                 + "; " + ("asymmetric" if max(abs(v[0]) for v in lean.values()) > LEAN_N
                           else "mirrored (no fore-aft asymmetry)")))
    flex = [m for m in ms if m in DESIGN_HINGE_HZ]
    ok = all(abs(hinge[m] - DESIGN_HINGE_HZ[m]) <= HINGE_TOL * DESIGN_HINGE_HZ[m] for m in flex)
    rows.append(("hinge natural frequency in water", "(DESIGN: ~" + " / ~".join(f"{DESIGN_HINGE_HZ[m]:g}" for m in flex)
                 + " Hz)", "~" + " / ~".join(f"{hinge[m]:.1f}" for m in flex) + " Hz",
                 "holds" if ok else ("stiff" if hinge[flex[0]] > DESIGN_HINGE_HZ[flex[0]] else "soft")))
    return rows


def markdown(rows: list[tuple[str, str, str, str]]) -> str:
    """The rows as a Markdown table."""
    out = ["| claim | paper | finbench | status |", "|---|---|---|---|"]
    out += [f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows]
    return "\n".join(out)


def write_readme(text: str) -> None:
    """Replaces the text between the fidelity markers of firmware/sim/README.md (appended when absent)."""
    doc = README.read_text(encoding="utf-8")
    block = f"{BEGIN}\n{text}\n{END}"
    if BEGIN in doc and END in doc:
        head, rest = doc.split(BEGIN, 1)
        doc = head + block + rest.split(END, 1)[1]
    else:
        doc = doc.rstrip("\n") + "\n\n## Fidelity against the paper\n\n" + block + "\n"
    README.write_text(doc, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    """Run (or reduce) the calibration tables and print or rewrite the fidelity table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--csv-dir", type=Path, help="reduce existing fin-calib CSVs instead of running fin-calib")
    ap.add_argument("--print", dest="print_only", action="store_true", help="print the table; README untouched")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="fin-calib material override for every fin (a candidate plant); implies --print")
    a = ap.parse_args(argv)
    sets = tuple(a.sets)
    with tempfile.TemporaryDirectory() as tmp:
        d = a.csv_dir or Path(tmp)
        if a.csv_dir is None:
            run_calib(d, sets=sets)
        missing = [m for m in MATERIALS if not (d / f"{m}.csv").is_file()]
        if missing:
            print(f"fidelity: {d / (missing[0] + '.csv')} missing: run without --csv-dir", file=sys.stderr)
            return 2
        subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/fin-calib"], check=True)
        data = {m: read_rows(d / f"{m}.csv") for m in MATERIALS}
    text = markdown(table(data, {m: hinge_hz(m, sets) for m in MATERIALS}))
    print(text)
    if not a.print_only and not sets:
        write_readme(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
