"""Benchmark: extraction of a full 864-gait campaign (target <= 30 s on 2 cores), scaling with 2x and 4x the data,
and the error of extracted thrust/power against the plant's truth channel. Prints its figures.

Usage: python tests/benchmarks/bench_extract.py [CAMPAIGN_DIR] [--workers N]
Without CAMPAIGN_DIR it records the default 864-gait campaign from sim://pdms-1-10?speed=max first (a few minutes).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from analysis.dataset import extract_all, find_recordings  # noqa: E402
from domain.tables import PAPER_GRID as _TABLE  # noqa: E402
from tests.analysis.sim_campaign import campaign_text, run_campaign  # noqa: E402

PAPER_GRID = dict(stroke=list(_TABLE["stroke_amplitude_deg"]), pitch=list(_TABLE["pitch_amplitude_deg"]),
                  freq=list(_TABLE["frequency_hz"]), offset=list(_TABLE["stroke_pitch_offset_deg"]))


def _timed(paths: list[Path], workers: int) -> tuple[float, int, list]:
    t0 = time.perf_counter()
    rows, report = extract_all(paths, workers=workers)
    return time.perf_counter() - t0, report.samples, rows


def main() -> None:
    """Record (if needed), extract at 1x/2x/4x, and print throughput and truth errors."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("campaign", nargs="?", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    tmp = None
    if args.campaign is None:
        tmp = tempfile.TemporaryDirectory()
        t0 = time.perf_counter()
        args.campaign = run_campaign(Path(tmp.name) / "pdms-1-10", campaign_text("pdms-1-10", **PAPER_GRID))
        print(f"recorded the 864-gait campaign in {time.perf_counter() - t0:.0f} s")
    paths = find_recordings([args.campaign])
    print(f"{len(paths)} recordings, {args.workers} workers")
    for factor in (1, 2, 4):
        wall, samples, rows = _timed(paths * factor, args.workers)
        print(f"  {factor}x: {len(paths) * factor} gaits, {samples / 1e6:.1f} M samples in {wall:.1f} s "
              f"= {samples / wall / 1e6:.2f} M samples/s")
        if factor == 1:
            g = [r.gait for r in rows]
    err_t = np.array([x["thrust_n"] - x.get("truth_thrust_n", np.nan) for x in g])
    err_p = np.array([x["power_w"] - x.get("truth_power_w", np.nan) for x in g])
    noise = np.array([x["thrust_std_n"] / np.sqrt(max(x["cycles_used"], 1)) for x in g])
    ok = np.isfinite(err_t)
    for name, err, unit in (("thrust", err_t, "N"), ("power", err_p, "W")):
        e = err[ok]
        print(f"{name} error vs truth ({unit}): mean {np.mean(e):+.4f}, std {np.std(e):.4f}, "
              f"p95 |err| {np.percentile(np.abs(e), 95):.4f}, max |err| {np.max(np.abs(e)):.4f}")
    print(f"median standard error of the thrust mean (noise floor): {np.nanmedian(noise):.4f} N")
    if tmp:
        tmp.cleanup()


if __name__ == "__main__":
    main()
