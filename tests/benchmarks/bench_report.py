"""Benchmark: `finbench report` on simulated campaigns of the three fins (target < 2 minutes). Prints its figures.

Usage: python tests/benchmarks/bench_report.py [DATASET] [--models MODELS] [--keep DIR]
Without DATASET it records a 216-gait campaign per fin from sim://MATERIAL?speed=max (stroke 0-55 x pitch 0-55 x
{1.5, 2} Hz x SPO {-22.5, 0, 45}), one material at a time (parallel runs on two cores lose samples), and extracts
it: several minutes, not part of the timed figure. The timed figure is the report build alone (CLI in-process).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from click.testing import CliRunner  # noqa: E402

from analysis.cli_report import report  # noqa: E402
from domain.materials import MATERIALS  # noqa: E402
from tests.analysis.sim_campaign import campaign_text, run_campaign  # noqa: E402

GRID = dict(stroke=[0, 15, 25, 32.5, 40, 55], pitch=[0, 15, 25, 32, 38, 55], freq=[1.5, 2.0], offset=[-22.5, 0, 45])


def record_dataset(base: Path) -> Path:
    """Record the three campaigns with the real `finbench run` and extract them into base/dataset."""
    import subprocess

    dirs = []
    for m in MATERIALS:
        t0 = time.perf_counter()
        dirs.append(run_campaign(base / m, campaign_text(m, **GRID, rest_s=0.3, max_loss=0.01)))
        print(f"recorded {m}: {time.perf_counter() - t0:.1f} s")
    out = base / "dataset"
    subprocess.run([sys.executable, "-m", "bench", "extract", *map(str, dirs), "-o", str(out)], check=True)
    return out


def main() -> None:
    """Record (if needed), build the report, print the build time and the computed conclusions."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("dataset", nargs="?", type=Path)
    ap.add_argument("--models", type=Path, default=None)
    ap.add_argument("--family", default="dnn")
    ap.add_argument("--keep", type=Path, default=None, help="write the report here (must not exist)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        dataset = args.dataset or record_dataset(Path(tmp))
        out = args.keep or Path(tmp) / "report"
        cli = [str(dataset), "-o", str(out)]
        if args.models:
            cli += ["--models", str(args.models), "--family", args.family]
        t0 = time.perf_counter()
        res = CliRunner().invoke(report, cli)
        wall = time.perf_counter() - t0
        print(res.output)
        if res.exit_code != 0:
            raise SystemExit(f"report failed ({res.exit_code})")
        pngs = sorted((out / "figures").glob("*.png"))
        size = (out / "report.html").stat().st_size
        print(f"report build: {wall:.1f} s (target < 120 s) | {len(pngs)} figures | report.html {size / 1e6:.1f} MB"
              f"{' | with models ' + str(args.models) if args.models else ''}")


if __name__ == "__main__":
    main()
