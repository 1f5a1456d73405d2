"""Campaign helpers for the reliability suite: campaign files, `finbench run/resume` in a subprocess, checks."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from bench import journal as jn
from domain.recording.reader import read_recording
from domain.recording.writer import sha256_of
from protocol.framing import FrameDecoder
from protocol.messages import EventKind, Samples

ROOT = Path(__file__).resolve().parents[2]
CAMPAIGN = """\
[campaign]
material = "rigid"
fin_id = "fin-rel"
operator = "reliability"
device = "{device}"
[sampling]
block_samples = 20
[gait]
cycles = {cycles}
rest_s = 0.2
settle_s = 0.2
retries = {retries}
max_sample_loss = {max_loss}
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = {strokes}
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def write_campaign(path: Path, device: str, cycles: int = 10, strokes: tuple[float, ...] = (15, 25, 40),
                   max_loss: float = 0.05, retries: int = 3) -> Path:
    """A small rigid-fin campaign file (one gait per stroke amplitude) against `device`."""
    path.write_text(CAMPAIGN.format(device=device, cycles=cycles, strokes=list(strokes), max_loss=max_loss,
                                    retries=retries))
    return path


def finbench(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """Runs `python -m bench ARGS` and returns the finished process."""
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout)


def samples_by_index(path: Path) -> dict[int, bytes]:
    """Sample index -> the sample row's bytes, for one recording."""
    rec = read_recording(path, validate=True)
    return {int(i): row.tobytes() for i, row in zip(rec.index, rec.sample_rows(), strict=True)}


def check_recording(path: Path, max_loss: float) -> dict[str, int]:
    """Checks one done gait's file: link counts agree with the sample gaps, the loss inside the gait is within the
    threshold, and the decoded samples equal a fresh decode of the raw bytes the file holds. Returns /fin/link."""
    rec = read_recording(path, wire=True, validate=True)
    link = rec.messages["/fin/link"][-1]
    idx = rec.index.astype(np.int64)
    assert len(idx) == link.samples_received
    expected = int(idx[-1] - idx[0] + 1)
    assert link.samples_expected == expected and link.samples_lost == expected - len(idx)
    events = {e.kind: e.sample_index for e in rec.messages["/fin/events"]}
    # an EVENT lost on the wire: the runner then judges the whole attempt's loss, and so does this check
    lo = events.get(EventKind.GAIT_STARTED, int(idx[0]))
    hi = events.get(EventKind.GAIT_DONE, int(idx[-1]))
    inside = int(np.count_nonzero((idx >= lo) & (idx <= hi)))
    assert (hi - lo + 1 - inside) / (hi - lo + 1) <= max_loss, path.name
    decoder, fresh = FrameDecoder(), {}
    for frame in decoder.feed(rec.wire_bytes("rx")):
        if isinstance(frame.message, Samples):
            for k, row in enumerate(frame.message.samples):
                fresh[frame.message.first_index + k] = row.tobytes()
    mine = {int(i): row.tobytes() for i, row in zip(rec.index, rec.sample_rows(), strict=True)}
    # frames read before the gait's tap was set (queued while the previous command waited) are not in its raw bytes
    common = mine.keys() & fresh.keys()
    assert len(common) >= 0.9 * len(mine), f"{path.name}: raw bytes hold {len(common)} of {len(mine)} samples"
    assert all(mine[i] == fresh[i] for i in common), f"{path.name}: recorded samples differ from the raw bytes"
    return {k: int(getattr(link, k)) for k in ("crc", "framing", "length", "sequence_gap", "samples_lost",
                                               "frames_lost")}


def done_checksums(out: Path) -> dict[str, str]:
    """gait_id -> sha256 of every gait the journal shows done (checked against the file on disk)."""
    state = jn.read(out)
    sums = {}
    for e in state.gaits.values():
        if e.state == "done":
            assert sha256_of(out / e.file) == e.sha256, e.gait_id
            sums[e.gait_id] = e.sha256
    return sums


def rss_mib(pid: int) -> float | None:
    """Resident set size of a process (MiB), None once it is gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def run_sampling_rss(cmd: list[str], cwd: Path, period_s: float = 0.5) -> tuple[
        subprocess.CompletedProcess[str], float, dict[str, list[tuple[float, float]]]]:
    """Run `cmd` (a `finbench run`), sampling the RSS of it and of its fin-sim child every `period_s` until it
    exits: (its exit status and output, wall seconds, {"runner (python)" | "fin-sim": [(seconds, MiB), ...]}).
    Output goes to files in `cwd` (a pipe nobody reads would stall a long run once its buffer fills)."""
    with open(cwd / "run.stdout", "w+") as out, open(cwd / "run.stderr", "w+") as err:
        proc = subprocess.Popen(cmd, cwd=cwd, stdout=out, stderr=err, text=True)
        wall, series = _sample(proc, period_s)
        out.seek(0)
        err.seek(0)
        return subprocess.CompletedProcess(cmd, proc.returncode, out.read(), err.read()), wall, series


def _sample(proc: subprocess.Popen[str], period_s: float) -> tuple[float, dict[str, list[tuple[float, float]]]]:
    t0 = time.monotonic()
    series: dict[str, list[tuple[float, float]]] = {"runner (python)": [], "fin-sim": []}
    for _ in range(int(55 * 3600 / period_s)):  # bounded: at most ~55 h of sampling
        if proc.poll() is not None:
            break
        now = time.monotonic() - t0
        runner = rss_mib(proc.pid)
        if runner is not None:
            series["runner (python)"].append((now, runner))
            for c in _children(proc.pid):
                try:
                    is_sim = b"fin-sim" in Path(f"/proc/{c}/cmdline").read_bytes()
                except OSError:
                    continue
                rss = rss_mib(c) if is_sim else None
                if rss is not None:
                    series["fin-sim"].append((now, rss))
        time.sleep(period_s)
    proc.wait(timeout=60)
    return time.monotonic() - t0, series


def rss_trend(points: list[tuple[float, float]], wall_s: float, sim_s: float) -> dict[str, float]:
    """Peak, slope per simulated hour and growth of an RSS series after its first fifth (the warm-up)."""
    t = np.array([p[0] for p in points]) / wall_s * sim_s / 3600.0  # simulated hours
    rss = np.array([p[1] for p in points])
    steady = t >= t[-1] / 5
    return {"peak_mib": float(rss.max()), "slope_mib_per_h": float(np.polyfit(t[steady], rss[steady], 1)[0]),
            "growth_mib": float(rss[-1] - rss[steady][0])}
