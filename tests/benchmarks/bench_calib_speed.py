"""Benchmark: fin-calib (the plant and the device's controller, no bench) in simulated seconds per CPU second, per fin.

Runs the 864-gait table of each material on one core each, one after the other, and prints fin-calib's own figures
(simulated time includes each gait's 0.2 s tare) with the load average. Target (issue 23): >= 500x real time per
core. Not a timed assert: it prints figures.

    python tests/benchmarks/bench_calib_speed.py [--materials rigid,pdms-1-10,pdms-1-20] [--limit 864] [--set k=v]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import tempfile
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[2] / "firmware"
TARGET = 500.0


def run(material: str, limit: int, sets: list[str]) -> tuple[int, float, float]:
    """(gaits, CPU seconds, simulated seconds) of one fin-calib run, parsed from its summary line."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [str(FIRMWARE / "build" / "fin-calib"), "--material", str(FIRMWARE / "sim" / "materials" /
                                                                        f"{material}.toml"),
               "--limit", str(limit), "-o", str(Path(tmp) / "out.csv")]
        for s in sets:
            cmd += ["--set", s]
        err = subprocess.run(cmd, check=True, capture_output=True, text=True).stderr
    m = re.search(r"(\d+) gaits in ([\d.]+) s CPU \(([\d.]+) s simulated", err)
    if m is None:
        raise SystemExit(f"bench_calib_speed: unexpected fin-calib output: {err.strip()}")
    return int(m.group(1)), float(m.group(2)), float(m.group(3))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--materials", default="rigid,pdms-1-10,pdms-1-20")
    ap.add_argument("--limit", type=int, default=864, help="gaits per material (the first N of the table)")
    ap.add_argument("--set", dest="sets", action="append", default=[], help="material override key=value")
    a = ap.parse_args()
    subprocess.run(["make", "-s", "-C", str(FIRMWARE), "build/fin-calib"], check=True)
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} ({os.cpu_count()} cores)")
    print("| material | gaits | CPU s | simulated s | x real time per core | target |")
    print("|---|---|---|---|---|---|")
    for mat in a.materials.split(","):
        n, cpu, sim = run(mat, a.limit, a.sets)
        ratio = sim / cpu if cpu > 0 else float("inf")
        print(f"| {mat} | {n} | {cpu:.2f} | {sim:.0f} | {ratio:.0f}x | {'ok' if ratio >= TARGET else 'BELOW'} "
              f"(>= {TARGET:.0f}x) |")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
