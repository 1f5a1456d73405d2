"""Runs a small campaign against the simulated bench with the real `finbench run` (for tests and benchmarks)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

TEMPLATE = """\
[campaign]
id = "{material}-test"
material = "{material}"
fin_id = "fin-test"
operator = "ci"
device = "sim://{material}?seed={seed}&speed=max"

[gait]
cycles = 10
settle_s = 0.2
rest_s = {rest_s}
max_sample_loss = {max_loss}

[grid]
stroke_amplitude_deg = {stroke}
pitch_amplitude_deg = {pitch}
frequency_hz = {freq}
stroke_pitch_offset_deg = {offset}
directions = {directions}
"""


def campaign_text(material: str, stroke: list[float], pitch: list[float], freq: list[float], offset: list[float],
                  directions: tuple[str, ...] = ("forward",), seed: int = 1, rest_s: float = 0.5,
                  max_loss: float = 0.001) -> str:
    """A campaign file over a small grid."""
    return TEMPLATE.format(material=material, seed=seed, stroke=stroke, pitch=pitch, freq=freq, offset=offset,
                           directions=list(directions), rest_s=rest_s, max_loss=max_loss).replace("'", '"')


def run_campaign(out_dir: Path, text: str) -> Path:
    """Write the campaign next to out_dir and run it with `finbench run --yes`; fail loudly if it fails."""
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    cfg = out_dir.with_suffix(".toml")
    cfg.write_text(text)
    proc = subprocess.run([sys.executable, "-m", "bench", "run", str(cfg), "--out", str(out_dir), "--yes"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"finbench run failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return out_dir
