"""Benchmark: the default 864-gait campaign against sim://pdms-1-10?speed=max (~27 simulated hours); prints wall time,
sample loss, and the RSS of the runner and of fin-sim over the run (peak, slope per simulated hour, growth after the
first fifth): the multi-day memory check.

Usage: bench_campaign.py [MAX_SAMPLE_LOSS] [--rest S]. MAX_SAMPLE_LOSS: default the template's 0.001 (lockstep
loses nothing, so keep it). --rest S: rest_s between gaits (template 2 s); 100 s makes the campaign last the paper's
~27 simulated hours per fin (~4 GB of recordings, ~10 min here).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from bench import journal  # noqa: E402
from tests.reliability.helpers import rss_trend, run_sampling_rss  # noqa: E402

TARGET_S = 15 * 60


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        subprocess.run([sys.executable, "-m", "bench", "campaign", "init", "c.toml"], cwd=cwd, check=True)
        args = sys.argv[1:]
        text = (cwd / "c.toml").read_text()
        if "--rest" in args:  # a longer rest between gaits: the paper's campaign length
            rest = args.pop(args.index("--rest") + 1)
            args.remove("--rest")
            text = text.replace("rest_s = 2.0 ", f"rest_s = {float(rest)} ")
        if args:  # a looser threshold, e.g. for a fault-injecting device
            text = text.replace("max_sample_loss = 0.001", f"max_sample_loss = {args[0]}")
        (cwd / "c.toml").write_text(text)
        proc, wall, rss = run_sampling_rss([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--yes",
                                            "--device", "sim://pdms-1-10?seed=1&speed=max"], cwd, 1.0)
        out, err = proc.stdout, proc.stderr
        files = sorted((cwd / "d").glob("*.mcap"))
        size = sum(f.stat().st_size for f in files)
        print(out.strip().splitlines()[-1] if out.strip() else err.strip().splitlines()[-1])
        state = journal.read(cwd / "d")
        entries = list(state.gaits.values())
        samples, lost = sum(e.samples for e in entries), sum(e.samples_lost for e in entries)
        retried = sum(e.attempts > 1 for e in entries)
        print(f"samples recorded {samples}, lost {lost} ({lost / max(samples, 1):.2e}), gaits retried {retried}, "
              f"states {dict((k, len(v)) for k, v in state.by_state().items() if v)}")
        print(f"864-gait campaign: {wall:.0f} s wall ({wall / 60:.1f} min; target <= {TARGET_S / 60:.0f} min: "
              f"{'ok' if wall <= TARGET_S else 'ABOVE TARGET'}), {len(files)} files, {size / 1e9:.2f} GB, exit "
              f"{proc.returncode}")
        sim_s = samples / 1000.0
        for name, points in rss.items():
            if len(points) < 10:
                print(f"RSS {name}: too few samples ({len(points)})")
                continue
            t = rss_trend(points, wall, sim_s)
            print(f"RSS {name} over {sim_s / 3600:.1f} simulated h: peak {t['peak_mib']:.1f} MiB, slope "
                  f"{t['slope_mib_per_h']:+.3f} MiB per simulated h, growth after the first fifth "
                  f"{t['growth_mib']:+.1f} MiB ({len(points)} samples)")


if __name__ == "__main__":
    main()
