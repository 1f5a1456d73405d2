"""Benchmark: the recorder's sustained throughput (samples/s, all channels) against the bench's 1 kHz rate."""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench.campaign import Gait, GaitStep  # noqa: E402
from domain.recording.writer import GaitRecorder  # noqa: E402
from protocol.framing import FrameDecoder, FrameEncoder  # noqa: E402
from protocol.messages import SAMPLE_DTYPE, Event, EventKind, Heartbeat, Samples, State, Status  # noqa: E402

BENCH_RATE_HZ = 1000
TARGET_HEADROOM = 50


def wire_stream(n_blocks: int, per_block: int) -> list[bytes]:
    """Encoded device frames as fin-sim would send them: SAMPLES blocks, a cycle event and a status every 50."""
    rng = np.random.default_rng(1)
    enc = FrameEncoder()
    out = []
    for b in range(n_blocks):
        rows = np.zeros(per_block, SAMPLE_DTYPE)
        for name in SAMPLE_DTYPE.names:
            rows[name] = rng.integers(0, 30000, per_block)
        out.append(enc.encode(Samples(first_index=b * per_block, t0_us=b * per_block * 1000, period_us=1000,
                                      samples=rows)))
        if b % 50 == 0:
            out.append(enc.encode(Event(kind=EventKind.CYCLE_BOUNDARY, device_time_us=b, cycle=b // 50,
                                        sample_index=b * per_block)))
            out.append(enc.encode(Status(state=State.RUNNING, fault_flags=0, device_time_us=b, samples_dropped=0)))
    return out


def run(n_blocks: int, per_block: int, decode: bool) -> float:
    """Samples per second through the recorder (and the frame decoder when `decode`)."""
    step = GaitStep(0, Gait(1.0, 25, 25, 0), Gait(1.0, 25, 25, 0), True, "run", "run")
    chunks = wire_stream(n_blocks, per_block)
    pre = [FrameDecoder().feed(c) for c in chunks] if not decode else None
    hb = FrameEncoder().encode(Heartbeat(host_time_ms=1))
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        rec = GaitRecorder(tmp, step.gait_id, {"campaign_id": "bench"}, {"campaign.toml": ("text/plain", b"x")})
        rec.gait(step.to_dict(), 10, 0)
        dec = FrameDecoder()
        for i, chunk in enumerate(chunks):
            now = time.time_ns()
            rec.raw("rx", chunk, now)
            frames = dec.feed(chunk) if decode else pre[i]  # type: ignore[index]
            for frame in frames:
                rec.frame(frame.message, now)
            if i % 10 == 0:
                rec.raw("tx", hb, now)
        rec.link_stats(dict(dec.errors), time.time_ns())
        done = rec.finish()
        dt = time.perf_counter() - t0
    assert rec.samples_received == n_blocks * per_block, "recorder lost samples"
    print(f"  {n_blocks * per_block} samples in {dt:.2f} s, file {done.size / 1e6:.1f} MB")
    return n_blocks * per_block / dt


def main() -> None:
    for per_block in (20, 40):
        for decode in (False, True):
            label = "recorder + frame decoder" if decode else "recorder alone"
            rate = run(20000 if per_block == 20 else 10000, per_block, decode)
            verdict = "ok" if rate / BENCH_RATE_HZ >= TARGET_HEADROOM else "BELOW TARGET"
            print(f"{label}, {per_block} samples/block: {rate:,.0f} samples/s = {rate / BENCH_RATE_HZ:,.0f}x "
                  f"the {BENCH_RATE_HZ} Hz bench rate (target >= {TARGET_HEADROOM}x: {verdict})")


if __name__ == "__main__":
    main()
