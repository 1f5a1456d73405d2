"""Benchmark: the default 864-gait campaign against sim://pdms-1-10?speed=max; prints wall time and sample loss.

Usage: bench_campaign.py [MAX_SAMPLE_LOSS] (default: the template's 0.001; lockstep loses nothing, so keep it).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

from bench import journal

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 15 * 60


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        subprocess.run([sys.executable, "-m", "bench", "campaign", "init", "c.toml"], cwd=cwd, check=True)
        if len(sys.argv) > 1:  # a looser threshold, e.g. for a fault-injecting device
            text = (cwd / "c.toml").read_text()
            (cwd / "c.toml").write_text(text.replace("max_sample_loss = 0.001", f"max_sample_loss = {sys.argv[1]}"))
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--yes",
                            "--device", "sim://pdms-1-10?seed=1&speed=max"], cwd=cwd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        files = sorted((cwd / "d").glob("*.mcap"))
        size = sum(f.stat().st_size for f in files)
        print(r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr.strip().splitlines()[-1])
        state = journal.read(cwd / "d")
        entries = list(state.gaits.values())
        samples, lost = sum(e.samples for e in entries), sum(e.samples_lost for e in entries)
        retried = sum(e.attempts > 1 for e in entries)
        print(f"samples recorded {samples}, lost {lost} ({lost / max(samples, 1):.2e}), gaits retried {retried}, "
              f"states {dict((k, len(v)) for k, v in state.by_state().items() if v)}")
        print(f"864-gait campaign: {wall:.0f} s wall ({wall / 60:.1f} min; target <= {TARGET_S / 60:.0f} min: "
              f"{'ok' if wall <= TARGET_S else 'ABOVE TARGET'}), {len(files)} files, {size / 1e9:.2f} GB, exit "
              f"{r.returncode}")


if __name__ == "__main__":
    main()
