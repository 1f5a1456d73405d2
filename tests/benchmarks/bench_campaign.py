"""Benchmark: the default 864-gait campaign against sim://pdms-1-10?speed=max; prints the wall time.

Usage: bench_campaign.py [MAX_SAMPLE_LOSS] (default: the template's 0.001).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
TARGET_S = 15 * 60


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        subprocess.run([sys.executable, "-m", "bench", "campaign", "init", "c.toml"], cwd=cwd, check=True)
        if len(sys.argv) > 1:  # e.g. 0.1 while fin-sim drops blocks around commands (see the bench report)
            text = (cwd / "c.toml").read_text()
            (cwd / "c.toml").write_text(text.replace("max_sample_loss = 0.001", f"max_sample_loss = {sys.argv[1]}"))
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "bench", "run", "c.toml", "--out", "d", "--yes",
                            "--device", "sim://pdms-1-10?seed=1&speed=max"], cwd=cwd, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        files = sorted((cwd / "d").glob("*.mcap"))
        size = sum(f.stat().st_size for f in files)
        print(r.stdout.strip().splitlines()[-1] if r.stdout.strip() else r.stderr.strip().splitlines()[-1])
        print(f"864-gait campaign: {wall:.0f} s wall ({wall / 60:.1f} min; target <= {TARGET_S / 60:.0f} min: "
              f"{'ok' if wall <= TARGET_S else 'ABOVE TARGET'}), {len(files)} files, {size / 1e9:.2f} GB, exit "
              f"{r.returncode}")


if __name__ == "__main__":
    main()
