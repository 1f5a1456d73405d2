"""Benchmark: simulated seconds per wall second of fin-sim in fast lockstep mode, telemetry read by Python.

Runs one long gait (sim://MATERIAL?speed=max), reads and decodes every SAMPLES block through bench.device (one
HEARTBEAT per block, the lockstep contract) and prints the figures. Not a timed assert; target >= 200x real time.
Usage: python tests/benchmarks/bench_sim_speed.py [--material pdms-1-10] [--cycles 60] [--frequency 1.0]
"""

from __future__ import annotations

import argparse
import statistics
import time

from bench.device import Device
from protocol.messages import Event, EventKind, Samples, SetGait, Start


def run(material: str, cycles: int, frequency: float) -> dict[str, float]:
    with Device.open(f"sim://{material}?seed=1&speed=max") as dev:
        dev.request(SetGait(frequency_hz=frequency, stroke_amplitude_deg=30.0, pitch_amplitude_deg=25.0,
                            stroke_pitch_offset_deg=0.0, cycles=cycles, direction=0))
        t0 = time.perf_counter()
        dev.request(Start())
        samples, blocks, first, last = 0, 0, None, None
        for f in dev.frames(timeout=5.0):
            m = f.message
            if isinstance(m, Samples):
                blocks += 1
                samples += len(m.samples)
                first = m.t0_us if first is None else first
                last = m.t0_us + m.period_us * len(m.samples)
                _ = m.samples["load_x"].mean()  # touch the data as a reader would
            elif isinstance(m, Event) and m.kind == EventKind.GAIT_DONE:
                break
        wall = time.perf_counter() - t0
        sim_s = (last - first) * 1e-6 if first is not None and last is not None else 0.0
        return {"sim_s": sim_s, "wall_s": wall, "speed_x": sim_s / wall if wall else 0.0, "samples": samples,
                "blocks": blocks, "samples_per_s": samples / wall if wall else 0.0,
                "bytes_per_s": dev.decoder.bytes_in / wall if wall else 0.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--material", default="pdms-1-10")
    ap.add_argument("--cycles", type=int, default=60)
    ap.add_argument("--frequency", type=float, default=1.0)
    ap.add_argument("--repeat", type=int, default=3, help="runs; the median and best are printed too")
    a = ap.parse_args()
    print(f"fin-sim fast lockstep, {a.material}, {a.cycles} cycles at {a.frequency:g} Hz, 1 kHz sampling:")
    speeds = []
    for _ in range(a.repeat):
        r = run(a.material, a.cycles, a.frequency)
        speeds.append(r["speed_x"])
        print(f"  simulated {r['sim_s']:.2f} s in {r['wall_s']:.3f} s wall -> {r['speed_x']:.0f}x real time; "
              f"{r['samples']} samples in {r['blocks']} blocks, {r['bytes_per_s'] / 1e6:.2f} MB/s read and decoded")
    print(f"  median {statistics.median(speeds):.0f}x, best {max(speeds):.0f}x real time (target >= 200x)")


if __name__ == "__main__":
    main()
