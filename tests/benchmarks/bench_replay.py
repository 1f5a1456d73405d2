"""Benchmark: replay timing error (median, p99, max) and drift over a 10-minute 1 kHz recording at speed 1 and 10.

The recording is made on the fly: one 600-cycle gait from fin-sim at speed=max (a minute or less), then re-stamped
as a real board would have delivered it: one read per device frame at the frame's device time (the sim's log
times are compressed). The real runner (bench.campaign_dir.start) then runs the same campaign against
replay://FILE?speed=S; the link records each chunk's deadline and when read() handed it to the host.
Error = handed - deadline; drift = the median error over the last tenth of the run minus that over the first tenth,
and the error's least-squares slope times the run's length; `span` compares the handed span with the recorded span
/ speed (it includes the first chunk's lateness and any shift for late host commands, `rebased`). Prints its
figures; asserts nothing about time.

Usage: python tests/benchmarks/bench_replay.py [--minutes 10] [--speeds 1,10] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from bench import campaign_dir  # noqa: E402
from bench.transport import open_link  # noqa: E402
from domain.recording import schemas  # noqa: E402
from protocol.framing import FrameDecoder  # noqa: E402
from protocol.messages import Event, Samples, Status  # noqa: E402

CAMPAIGN = """\
[campaign]
id = "bench-replay"
material = "pdms-1-10"
fin_id = "bench"
operator = "bench"
device = "sim://pdms-1-10?seed=1&speed=max"
[sampling]
sample_rate_hz = 1000
block_samples = 20
[gait]
cycles = {cycles}
rest_s = 0.5
settle_s = 0.2
[grid]
stroke_amplitude_deg = [32.5]
pitch_amplitude_deg = [25]
frequency_hz = [1.0]
stroke_pitch_offset_deg = [-22.5]
"""


class QuietUI:
    """The runner's UI, silent."""

    def start(self, total: int, done: int) -> None: ...
    def gait(self, step: object, attempt: int) -> None: ...
    def advance(self, step: object, state: str) -> None: ...
    def warn(self, line: str) -> None: ...
    def interrupted(self) -> str | None: return None
    def close(self) -> None: ...


def record(work: Path, minutes: float) -> tuple[Path, Path]:
    """One gait of `minutes` from fin-sim at speed=max; returns (campaign file, recording)."""
    cfg = work / "campaign.toml"
    cfg.write_text(CAMPAIGN.format(cycles=int(minutes * 60)))
    out = work / "sim"
    proc = subprocess.run([sys.executable, "-m", "bench", "run", str(cfg), "--out", str(out), "--yes"],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"recording failed: {proc.stderr[-2000:]}")
    return cfg, next(out.glob("*.mcap"))


def _device_us(frame: object) -> int | None:
    m = frame.message  # type: ignore[attr-defined]
    if isinstance(m, Samples):
        return m.t0_us + (len(m.samples) - 1) * m.period_us
    if isinstance(m, Event | Status):
        return m.device_time_us
    return None


def restamp(src: Path, dst: Path) -> int:
    """Copy a recording with /raw/rx split into one chunk per frame at its device time (as a 1 kHz board would
    deliver it) and each /raw/tx chunk placed just after the rx bytes its host had read. Returns rx chunks."""
    with open(src, "rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        messages = list(reader.iter_messages(log_time_order=True))
        meta = list(reader.iter_metadata())
        attachments = list(reader.iter_attachments())
    topic = {cid: ch.topic for cid, ch in summary.channels.items()}
    raw_cls = schemas.CLASSES["RawBytes"]
    base = messages[0][2].log_time
    decoder, latest, last_new = FrameDecoder(), 0, base
    out: list[tuple[int, int, bytes]] = []  # (channel id, log time, data)
    rx_chunks = 0
    rx_offset = 0
    for _, channel, msg in messages:
        t = topic[channel.id]
        if t == "/raw/rx":
            data = raw_cls.FromString(msg.data).data
            start = 0
            for i in range(1, len(data)):  # cut after each frame's closing delimiter
                if data[i - 1] != 0 and data[i] == 0:
                    for f in decoder.feed(data[start:i + 1]):
                        latest = max(latest, _device_us(f) or latest)
                    last_new = max(last_new + 1, base + latest * 1000)
                    out.append((channel.id, last_new, raw_cls(offset=rx_offset, data=data[start:i + 1])
                                .SerializeToString()))
                    rx_offset += i + 1 - start
                    rx_chunks += 1
                    start = i + 1
            if start < len(data):
                decoder.feed(data[start:])
                last_new += 1
                out.append((channel.id, last_new, raw_cls(offset=rx_offset, data=data[start:]).SerializeToString()))
                rx_offset += len(data) - start
                rx_chunks += 1
        elif t == "/raw/tx":
            last_new += 1  # strictly after the bytes its host had read, strictly before the next ones
            out.append((channel.id, last_new, msg.data))
        else:
            out.append((channel.id, msg.log_time, msg.data))
    with open(dst, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library="finbench bench_replay")
        for sid, s in summary.schemas.items():
            w.register_schema(s.name, s.encoding, s.data)
            assert sid
        for cid, ch in summary.channels.items():
            w.register_channel(ch.topic, ch.message_encoding, ch.schema_id, ch.metadata)
            assert cid
        for m in meta:
            w.add_metadata(m.name, dict(m.metadata))
        for a in attachments:
            w.add_attachment(a.log_time, a.create_time, a.name, a.media_type, a.data)
        seq: dict[int, int] = {}
        for cid, log_time, data in out:
            seq[cid] = seq.get(cid, 0) + 1
            w.add_message(cid, log_time, data, log_time, seq[cid])
        w.finish()
    return rx_chunks


def replay(cfg: Path, rec: Path, speed: float, work: Path) -> dict[str, float]:
    """The runner against replay://rec?speed=S; timing figures from the link's record."""
    links: list[object] = []

    def opener(url: str) -> object:
        link = open_link(url)
        links.append(link)
        return link

    out = work / f"replayed-{speed:g}"
    t0 = time.monotonic()
    outcome = campaign_dir.start(cfg, out, f"replay://{rec}?speed={speed:g}", True, QuietUI(), opener,
                                 lambda _: True, dt.datetime.now(dt.UTC))
    wall = time.monotonic() - t0
    if outcome.exit_code != 0:
        raise SystemExit(f"replay at speed {speed:g} failed: {outcome.message}")
    mock = links[-1].mock  # type: ignore[attr-defined]
    deadline, sent = np.array(mock.timing.deadline), np.array(mock.timing.sent)
    err_ms = (sent - deadline) * 1e3
    logs = np.array([c.log_ns for c in mock.script.chunks[:len(sent)]], dtype=np.float64) * 1e-9
    span = (logs[-1] - logs[0]) / speed
    span_err_ms = ((sent[-1] - sent[0]) - span) * 1e3
    slope = np.polyfit(sent - sent[0], err_ms, 1)[0] * span  # ms of error gained over the run
    tenth = max(1, len(err_ms) // 10)
    first, last = float(np.median(err_ms[:tenth])), float(np.median(err_ms[-tenth:]))
    return {"chunks": len(err_ms), "wall_s": wall, "span_s": span, "median_ms": float(np.median(err_ms)),
            "p99_ms": float(np.percentile(err_ms, 99)), "max_ms": float(err_ms.max()), "drift_ms": last - first,
            "slope_ms": float(slope), "span_err_ms": span_err_ms, "rebased_ms": mock.timing.rebased_s * 1e3}


def main() -> None:
    """Record, restamp, replay at each speed, print the figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--speeds", default="1,10")
    ap.add_argument("--keep", type=Path, help="work in this directory (kept) instead of a temporary one")
    args = ap.parse_args()
    tmp = None if args.keep else tempfile.TemporaryDirectory()
    work = args.keep or Path(tmp.name)  # type: ignore[union-attr]
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    cfg, sim_rec = record(work, args.minutes)
    rec = work / "realtime.mcap"
    chunks = restamp(sim_rec, rec)
    print(f"recorded {args.minutes:g} min at 1 kHz from fin-sim in {time.monotonic() - t0:.0f} s; "
          f"{chunks} device->host chunks ({rec.stat().st_size / 1e6:.0f} MB)")
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
    print("speed  chunks  span_s  wall_s  median_ms  p99_ms  max_ms  drift_ms  slope_ms  span_err_ms  rebased_ms")
    for speed in (float(s) for s in args.speeds.split(",")):
        r = replay(cfg, rec, speed, work)
        print(f"{speed:5g}  {r['chunks']:6d}  {r['span_s']:6.1f}  {r['wall_s']:6.1f}  {r['median_ms']:9.3f}  "
              f"{r['p99_ms']:6.3f}  {r['max_ms']:6.2f}  {r['drift_ms']:8.3f}  {r['slope_ms']:8.3f}  "
              f"{r['span_err_ms']:11.3f}  {r['rebased_ms']:10.3f}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
