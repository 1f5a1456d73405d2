"""Writes synthetic but real per-gait MCAP recordings (via domain.recording.writer) whose true values are known."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from domain.channels import CHANNELS
from domain.recording.writer import GaitRecorder
from protocol import messages as m

NOMINAL = {c.field: (c.per_count, c.zero_counts) for c in CHANNELS}  #: field -> (gain, offset): the nominal scaling
CALIBRATION = {"channels": {k: {"gain": g, "offset": o} for k, (g, o) in NOMINAL.items()}}


def _counts(name: str, value: np.ndarray) -> np.ndarray:
    gain, offset = NOMINAL[name]
    return np.clip(np.round(value / gain + offset), 0, 65535).astype(np.uint16)


def write_gait(
    directory: Path,
    gait_id: str = "g0001_f1.500_s30_p20_o22.5_fwd",
    f: float = 1.5,
    stroke: float = 30.0,
    pitch: float = 20.0,
    offset: float = 22.5,
    cycles: int = 10,
    cycles_run: int | None = None,
    thrust: float = 0.8,
    power_current: float = 1.2,
    tare_offset_n: float = 0.05,
    lag_s: float = 0.03,
    drop_block: int | None = None,
    saturate: bool = False,
    seed: int = 0,
    fs: float = 1000.0,
    block: int = 25,
) -> Path:
    """One gait: ramp-in half cycle, `cycles_run` steady cycles, ramp-out; returns the finished file path."""
    rng = np.random.default_rng(seed)
    cycles_run = cycles if cycles_run is None else cycles_run
    period = 1 / f
    t = np.arange(0, (cycles_run + 1) * period + 0.4, 1 / fs)
    tau = t - 0.2 - 0.5 * period
    cyc = np.where(tau < 0, 0, np.minimum(np.floor(tau / period) + 1, cycles_run + 1)).astype(np.uint16)
    rise = np.clip((t - 0.2) / (0.5 * period), 0, 1)
    env = rise * np.clip((0.2 + (cycles_run + 1) * period - t) / (0.5 * period), 0, 1)
    ph = 2 * np.pi * f * (tau - lag_s)
    s_deg = env * stroke * np.sin(ph) + rng.normal(0, 0.07, len(t))
    p_deg = env * pitch * np.sin(ph + np.radians(90.0 + offset)) + rng.normal(0, 0.07, len(t))
    thrust_n = tare_offset_n + env * (thrust + 0.6 * np.sin(2 * ph)) + rng.normal(0, 0.005, len(t))
    if saturate:
        thrust_n = thrust_n * 30
    samples = np.zeros(len(t), m.SAMPLE_DTYPE)
    samples["stroke_pot"] = _counts("stroke_pot", s_deg)
    samples["pitch_pot"] = _counts("pitch_pot", p_deg)
    samples["load_x"] = _counts("load_x", thrust_n)
    samples["load_y"] = _counts("load_y", 0.2 * env * np.sin(ph))
    samples["load_z"] = _counts("load_z", np.zeros(len(t)))
    samples["stroke_current"] = _counts("stroke_current", env * power_current + 0.02 * rng.normal(size=len(t)))
    samples["pitch_current"] = _counts("pitch_current", np.full(len(t), 0.1))
    samples["supply"] = _counts("supply", np.full(len(t), 4.98))
    samples["cycle"] = cyc
    gait = {"gait_id": gait_id, "frequency_hz": f, "stroke_amplitude_deg": stroke, "pitch_amplitude_deg": pitch,
            "stroke_pitch_offset_deg": offset, "direction": "forward", "cycles": cycles}
    meta = {"campaign_id": "synthetic", "material": "pdms-1-10", "fin_id": "fin-A", "gait_id": gait_id,
            "gait": gait, "calibration": CALIBRATION}
    rec = GaitRecorder(directory, gait_id, meta)
    rec.tare(m.TareResult(*(float(x) for x in (_counts("load_x", np.array([tare_offset_n]))[0], 32768, 32768)), 250), 0)
    for i, start in enumerate(range(0, len(t), block)):
        if i == drop_block:
            continue
        chunk = samples[start : start + block]
        rec.samples(m.Samples(start, int(t[start] * 1e6), int(1e6 / fs), chunk), int(t[start] * 1e9))
    for k in range(1, cycles_run + 1):
        rec.truth(m.SimTruth(k, thrust, 0.0, 0.0, 4.98 * (power_current + 0.1), stroke, pitch), 0)
    return rec.finish().path


def write_campaign(tmp: Path, extra: tuple = ()) -> Path:
    """tmp/camp: three real recordings journaled done (the journal a run writes: header, gait entries with sha256),
    then the bench.journal.GaitEntry rows of `extra` (failed or skipped gaits, say)."""
    from bench import journal as jn
    from domain.checksum import sha256_of

    d = tmp / "camp"
    d.mkdir()
    entries = []
    for i, stroke in enumerate((20.0, 30.0, 40.0)):
        gid = f"g{i:04d}_f1.500_s{stroke:.0f}_p20_o22.5_fwd"
        path = write_gait(d, gait_id=gid, stroke=stroke, cycles=8, seed=i)
        entries.append(jn.GaitEntry(i, gid, "done", path.name, sha256_of(path)))
    jn.Journal.create(d, {"campaign_id": "c", "material": "pdms-1-10", "device": "sim://pdms-1-10"},
                      entries + list(extra))
    return d
