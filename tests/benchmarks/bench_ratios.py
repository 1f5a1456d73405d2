"""Benchmark: every stage as a ratio to its own baseline, both measured in this one run, interleaved (issue 22).

On a shared machine absolute figures move with the other jobs; a ratio of two figures measured side by side, in
alternating rounds, does not (much). Rows (ratio = project / baseline; for the replay row baseline / project error):

- campaign on sim://pdms-1-10?speed=max: simulated seconds per CPU-second (this process + fin-sim) against
  fin-calib, the same plant and controller without the bench (acceptance >= 0.6);
- extraction: samples per second of analysis.dataset.extract_all against reading and protobuf-decoding every
  message with the mcap library (acceptance >= 1.0);
- dense fast path (DenseFastPath of the project's DNN) against a bare nn.Sequential of the same size, batch 1, 16,
  256, 4096 (acceptance >= 1.0 each); the LSTM net against a bare nn.LSTM + Linear; LSTM GPS decision p99 in thread
  CPU time (acceptance <= 5 ms);
- replay timing error p99 at speed 1 (the real runner against replay://) against a bare sleep-to-deadline loop over
  the same deadlines (acceptance: project <= 1.5x the bare loop's) and the drift over the run.

Usage: bench_ratios.py [--quick] [--only ROW,...] [--keep DIR] [--campaign DIR] [--replay-minutes M]
  --quick: a 48-gait campaign, an 18-second replay, fewer rounds (under 3 minutes);
  default: the paper-size 864-gait campaign (its recordings are the extraction row's data), a 10-minute replay.
One torch thread. Prints every figure and the load average before and after each row; asserts nothing.
Measured (docs/performance.md has the tables): full run at load 4-13, campaign 0.14, replay p99 0.09x the bare
loop's in the real-time class (0.67x normal), no drift over 10 minutes; --quick at load 3-4 (101 s): campaign 0.18,
replay 1.47x (real-time) / 3.27x (normal). Extraction after its second pass (--only extraction, load 7.3-8.9):
1.59 (1 worker) / 1.44 (2 workers) for the 864 gaits, 1.53 / 1.25 for the 48 of --quick.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from bench import campaign_dir  # noqa: E402
from bench import journal as jn  # noqa: E402
from bench.transport import open_link  # noqa: E402

FIN_CALIB = ROOT / "firmware" / "build" / "fin-calib"
MATERIAL = "pdms-1-10"
#: fin-calib's table order (firmware/sim/fin_calib_main.c): index -> frequency; 0.2 s tare + (2 x 0.5 ramp + 10) cycles
CALIB_FREQS = (0.75, 1.0, 1.25, 1.5, 1.75, 2.0)
QUICK_GRID = {"stroke_amplitude_deg": "[15, 32.5]", "pitch_amplitude_deg": "[25, 38]",
              "frequency_hz": "[0.75, 1.0, 1.25, 1.5, 1.75, 2.0]", "stroke_pitch_offset_deg": "[-22.5, 22.5]"}
RESULTS: list[tuple[str, str, str, str, str]] = []  #: (stage, project, baseline, ratio, acceptance)


class QuietUI:
    """The runner's UI, silent."""

    def start(self, total: int, done: int) -> None: ...
    def gait(self, step: object, attempt: int) -> None: ...
    def advance(self, step: object, state: str) -> None: ...
    def warn(self, line: str) -> None: ...
    def interrupted(self) -> str | None: return None
    def close(self) -> None: ...


def load() -> str:
    return "load {:.1f} {:.1f} {:.1f}".format(*os.getloadavg())


def row(stage: str, project: str, baseline: str, ratio: str, acceptance: str) -> None:
    RESULTS.append((stage, project, baseline, ratio, acceptance))
    print(f"  -> {stage}: project {project}; baseline {baseline}; ratio {ratio} ({acceptance}); {load()}",
          flush=True)


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


# ---------------------------------------------------------------------------------------------- campaign


def campaign_file(work: Path, quick: bool, name: str) -> Path:
    """The template campaign (finbench campaign init) against sim:// at speed=max; the 48-gait grid with --quick."""
    cfg = work / f"{name}.toml"
    subprocess.run([sys.executable, "-m", "bench", "campaign", "init", str(cfg)], check=True, capture_output=True)
    text = cfg.read_text()
    if quick:
        lines = []
        for line in text.splitlines():
            key = line.split("=")[0].strip()
            lines.append(f"{key} = {QUICK_GRID[key]}" if key in QUICK_GRID else line)
        text = "\n".join(lines) + "\n"
    cfg.write_text(text)
    return cfg


def run_project_campaign(cfg: Path, out: Path) -> dict[str, float]:
    """The real runner in this process (campaign_dir.start, as `finbench run --yes`); CPU of this process and of
    fin-sim (a child, reaped when the link closes)."""
    c0, k0, t0 = time.process_time(), children_cpu(), time.perf_counter()
    outcome = campaign_dir.start(cfg, out, f"sim://{MATERIAL}?seed=1&speed=max", True, QuietUI(), open_link,
                                 lambda _: True, dt.datetime.now(dt.UTC), interactive=False)
    wall, host, sim = time.perf_counter() - t0, time.process_time() - c0, children_cpu() - k0
    if outcome.exit_code != 0:
        raise SystemExit(f"campaign failed: {outcome.message}")
    samples = sum(e.samples for e in jn.read(out).gaits.values())
    return {"sim_s": samples / 1000.0, "wall_s": wall, "cpu_s": host + sim, "host_cpu_s": host, "fin_sim_cpu_s": sim,
            "gaits": len(list(out.glob("*.mcap")))}


def run_fin_calib(limit: int, work: Path) -> dict[str, float]:
    """fin-calib over the first `limit` gaits of the table: simulated seconds from its gait timing, CPU from rusage."""
    k0, t0 = children_cpu(), time.perf_counter()
    subprocess.run([str(FIN_CALIB), "--material", str(ROOT / "firmware" / "sim" / "materials" / f"{MATERIAL}.toml"),
                    "--seed", "1", "--limit", str(limit), "-o", str(work / "calib.csv")], check=True,
                   capture_output=True)
    wall, cpu = time.perf_counter() - t0, children_cpu() - k0
    sim_s = sum(0.2 + 11.0 / CALIB_FREQS[(i // 4) % 6] for i in range(limit))
    return {"sim_s": sim_s, "wall_s": wall, "cpu_s": cpu}


def campaign_rows(work: Path, quick: bool) -> Path:
    """Project campaign and fin-calib alternating; returns the directory of the (last) project campaign."""
    if not FIN_CALIB.exists():
        subprocess.run(["make", "-C", str(ROOT / "firmware"), "host"], check=True, capture_output=True)
    cfg = campaign_file(work, quick, "campaign")
    rounds = 2 if quick else 1
    limit = 288 if quick else 864
    proj, base = [], []
    out = work / "campaign-0"
    for i in range(rounds):
        b = run_fin_calib(limit, work)
        base.append(b["sim_s"] / b["cpu_s"])
        print(f"  fin-calib {limit} gaits: {b['sim_s']:.0f} s simulated in {b['cpu_s']:.2f} CPU-s "
              f"({b['wall_s']:.2f} s wall) -> {base[-1]:.0f}x per CPU-s; {load()}", flush=True)
        out = work / f"campaign-{i}"
        p = run_project_campaign(cfg, out)
        proj.append(p["sim_s"] / p["cpu_s"])
        print(f"  campaign {p['gaits']:.0f} gaits: {p['sim_s']:.0f} s simulated in {p['wall_s']:.1f} s wall "
              f"({p['sim_s'] / p['wall_s']:.0f}x real time), {p['cpu_s']:.1f} CPU-s (bench {p['host_cpu_s']:.1f}, "
              f"fin-sim {p['fin_sim_cpu_s']:.1f}: {p['sim_s'] / p['fin_sim_cpu_s']:.0f}x per its CPU-s) -> "
              f"{proj[-1]:.0f}x per CPU-s; "
              f"{load()}", flush=True)
    b = run_fin_calib(limit, work)
    base.append(b["sim_s"] / b["cpu_s"])
    print(f"  fin-calib {limit} gaits: {base[-1]:.0f}x per CPU-s; {load()}", flush=True)
    pm, bm = statistics.median(proj), statistics.median(base)
    row(f"campaign sim:// speed=max ({p['gaits']:.0f} gaits)", f"{pm:.0f}x per CPU-s",
        f"fin-calib {bm:.0f}x per CPU-s", f"{pm / bm:.2f}", ">= 0.6")
    return out


# ---------------------------------------------------------------------------------------------- extraction


def bare_decode(paths: list[Path], topics: list[str] | None) -> int:
    """Read and protobuf-decode every message (of `topics`, None: all) with the mcap library; samples seen. The
    library's defaults: no CRC is checked (the project's figure includes its checks: the data-section and summary
    CRCs, every chunk CRC, and the sha256 of each gait in the campaign journal)."""
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    n = 0
    for p in paths:
        with open(p, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(topics=topics, log_time_order=False):
                if channel.topic == "/fin/samples":
                    n += len(msg.stroke_pot)
    return n


def extraction_rows(campaign: Path, quick: bool) -> None:
    from analysis.dataset import default_workers, extract_all, find_recordings
    from domain.recording.reader import TOPICS

    paths = find_recordings([campaign])
    rounds = 3 if quick else 2
    res: dict[str, list[float]] = {"bare_all": [], "bare_topics": [], "project_1": [], "project_2": []}
    cpu: dict[str, list[float]] = {k: [] for k in res}  #: samples per CPU-second (this process + its children)
    samples = 0
    for _ in range(rounds):
        for key in res:
            t0, c0 = time.perf_counter(), time.process_time() + children_cpu()
            if key == "bare_all":
                samples = bare_decode(paths, None)
            elif key == "bare_topics":
                samples = bare_decode(paths, list(TOPICS))
            else:
                workers = 1 if key == "project_1" else 2
                _, report = extract_all(paths, workers=workers)
                samples = report.samples
            res[key].append(samples / (time.perf_counter() - t0))
            cpu[key].append(samples / (time.process_time() + children_cpu() - c0))
    m = {k: statistics.median(v) / 1e6 for k, v in res.items()}
    mc = {k: statistics.median(v) / 1e6 for k, v in cpu.items()}
    print(f"  {len(paths)} recordings, {samples / 1e6:.2f} M samples; M samples/s (median of {rounds}): "
          + ", ".join(f"{k} {v:.2f}" for k, v in m.items()) + "; per CPU-s: "
          + ", ".join(f"{k} {v:.2f}" for k, v in mc.items()), flush=True)
    row("extraction, 1 worker", f"{m['project_1']:.2f} M samples/s",
        f"mcap read + decode every message {m['bare_all']:.2f} M/s", f"{m['project_1'] / m['bare_all']:.2f}",
        ">= 1.0")
    row(f"extraction, 2 workers ({os.cpu_count()} cores; the default for these: {default_workers(len(paths))})",
        f"{m['project_2']:.2f} M samples/s", f"mcap read + decode every message {m['bare_all']:.2f} M/s",
        f"{m['project_2'] / m['bare_all']:.2f}", ">= 1.0 (stretch 10 M/s)")
    row("extraction, 1 worker, per CPU-second", f"{mc['project_1']:.2f} M samples/CPU-s",
        f"mcap read + decode every message {mc['bare_all']:.2f} M/CPU-s", f"{mc['project_1'] / mc['bare_all']:.2f}",
        "(informative: CPU time moves less with the load)")
    row("extraction, 1 worker, vs decoding only its topics", f"{m['project_1']:.2f} M samples/s",
        f"mcap decode of the extraction topics {m['bare_topics']:.2f} M/s",
        f"{m['project_1'] / m['bare_topics']:.2f}", "(stricter; informative)")


# ---------------------------------------------------------------------------------------------- models


def _interleaved(fns: dict[str, Callable[[], object]], rounds: int, reps: int) -> dict[str, float]:
    """Median seconds per call of each function, measured in alternating rounds of `reps` calls."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for f in fns.values():
        f()  # warm up
    for _ in range(rounds):
        for k, f in fns.items():
            t0 = time.perf_counter()
            for _ in range(reps):
                f()
            times[k].append((time.perf_counter() - t0) / reps)
    return {k: statistics.median(v) for k, v in times.items()}


def model_rows(quick: bool) -> None:
    import torch
    from torch import nn

    torch.set_num_threads(1)
    from analysis.models.neural import DNN, LSTM, DenseFastPath
    from analysis.models.predict import ForwardModel

    rounds = 5 if quick else 15
    dnn = DNN().eval()
    fast = DenseFastPath.from_net(dnn)
    assert fast is not None
    sizes = [(m.in_features, m.out_features) for m in dnn.net if isinstance(m, nn.Linear)]
    mods: list[nn.Module] = []
    for i, (a, b) in enumerate(sizes):
        mods += [nn.Linear(a, b)] + ([nn.SiLU()] if i < len(sizes) - 1 else [])
    bare = nn.Sequential(*mods).eval()
    fm = ForwardModel(dnn, {"family": "dnn", "material": MATERIAL})
    with torch.inference_mode():
        for batch in (1, 16, 256, 4096):
            x = torch.rand(batch, 5) * torch.tensor([1.25, 55, 55, 67.5, 0]) + torch.tensor([0.75, 0, 0, -22.5, 0])
            xn = x.numpy().copy()
            reps = max(3, 20000 // (batch + 50))
            t = _interleaved({"fast": lambda x=x: fast(x), "module": lambda x=x: dnn(x), "bare": lambda x=x: bare(x),
                              "predict": lambda xn=xn: fm.predict(xn)}, rounds, reps)
            rate = {k: batch / v for k, v in t.items()}
            print(f"  DNN 3x128 batch {batch}: gaits/s fast path {rate['fast']:,.0f}, module {rate['module']:,.0f}, "
                  f"ForwardModel.predict {rate['predict']:,.0f}, bare nn.Sequential {rate['bare']:,.0f}", flush=True)
            row(f"DNN fast path, batch {batch}", f"{rate['fast']:,.0f} gaits/s", f"bare nn.Sequential "
                f"{rate['bare']:,.0f}/s", f"{rate['fast'] / rate['bare']:.2f}", ">= 1.0 (lead's area)")
        lstm = LSTM().eval()
        batch = 1024
        x = torch.rand(batch, 5) * torch.tensor([1.25, 55, 55, 67.5, 0]) + torch.tensor([0.75, 0, 0, -22.5, 0])
        bare_lstm = nn.LSTM(lstm.lstm.input_size, lstm.hidden, num_layers=lstm.layers, batch_first=True).eval()
        head = nn.Linear(lstm.hidden, 2).eval()
        seq = torch.rand(batch, lstm.steps, lstm.lstm.input_size)
        t = _interleaved({"project": lambda: lstm(x), "bare": lambda: head(bare_lstm(seq)[0]).mean(dim=1)},
                         rounds, 2)
        rate = {k: batch / v for k, v in t.items()}
        row(f"LSTM batched ({batch})", f"{rate['project']:,.0f} gaits/s", f"bare nn.LSTM + Linear "
            f"{rate['bare']:,.0f}/s", f"{rate['project'] / rate['bare']:.2f}", "(lead's area)")
    from analysis.inverse.forward import TorchForward
    from analysis.inverse.threads import single_thread_blas
    from tests.benchmarks.bench_inverse import latency

    single_thread_blas()
    model = TorchForward(ForwardModel(LSTM(), {"family": "lstm", "material": MATERIAL}))
    r = latency(model, "gps", 30 if quick else 100)
    row("LSTM GPS decision (untrained 2x32 LSTM)", f"p99 {r['cpu_p99_ms']:.2f} ms thread CPU "
        f"(p50 {r['cpu_p50_ms']:.2f}; wall p99 {r['p99_ms']:.2f})", "-", "-", "<= 5 ms (lead's area)")


# ---------------------------------------------------------------------------------------------- replay


def bare_loop(deadlines: np.ndarray) -> np.ndarray:
    """A bare sleep-to-deadline loop over the same schedule (shifted to now): error of each wake-up, seconds."""
    shift = time.monotonic() + 0.05 - deadlines[0]
    err = np.empty(len(deadlines))
    for i, d in enumerate(deadlines + shift):
        now = time.monotonic()
        if d > now:
            time.sleep(d - now)
        err[i] = time.monotonic() - d
    return err


def _drift_ms(err_ms: np.ndarray) -> float:
    tenth = max(1, len(err_ms) // 10)
    return float(np.median(err_ms[-tenth:]) - np.median(err_ms[:tenth]))


def _timed_replay(cfg: Path, rec: Path, work: Path, real_time: bool) -> tuple[dict[str, float], float]:
    """The runner against replay://rec?speed=1 with or without the real-time class; (figures, CPU share)."""
    from bench.transport import replay as rp
    from tests.benchmarks.bench_replay import replay

    saved = os.environ.get(rp.RT_ENV)
    os.environ[rp.RT_ENV] = "1" if real_time else "0"
    try:
        c0, t0 = time.process_time(), time.perf_counter()
        r = replay(cfg, rec, 1.0, work / ("rt" if real_time else "normal"))
        share = (time.process_time() - c0) / (time.perf_counter() - t0)
    finally:
        if saved is None:
            os.environ.pop(rp.RT_ENV, None)
        else:
            os.environ[rp.RT_ENV] = saved
    return r, share


def replay_rows(work: Path, minutes: float) -> None:
    from bench.replay.script import load as load_script
    from tests.benchmarks.bench_replay import record, restamp

    cfg, sim_rec = record(work, minutes)
    rec = work / "realtime.mcap"
    restamp(sim_rec, rec)
    # the schedule the mock keeps at speed 1: the recorded chunk times (bench.replay.mock.ReplayMock.deadline)
    script = load_script(rec, str(rec))
    log = np.array([c.log_ns for c in script.chunks], dtype=np.float64) * 1e-9
    thirds = np.array_split(log, 3)
    # bare loop, project (real-time class where permitted), bare loop, project (normal class), bare loop
    bare, bare_cpu, drifts, runs = [], [], [], {}
    for step in range(5):
        if step % 2 == 0:
            c0, t0 = time.process_time(), time.perf_counter()
            err = bare_loop(thirds[step // 2]) * 1e3
            bare_cpu.append((time.process_time() - c0) / (time.perf_counter() - t0))
            bare.append(err)
            drifts.append(_drift_ms(err))
        else:
            rt = step == 1
            runs[rt] = _timed_replay(cfg, rec, work, rt)
    all_bare = np.concatenate(bare)
    bp99 = float(np.percentile(all_bare, 99))
    print(f"  bare loop: {len(all_bare)} deadlines, error median {np.median(all_bare):.3f} ms, p99 {bp99:.3f} ms, "
          f"drift per third {', '.join(f'{d:+.3f}' for d in drifts)} ms, CPU {statistics.mean(bare_cpu):.1%} "
          "of a core", flush=True)
    for rt, (r, share) in sorted(runs.items(), reverse=True):
        mode = "real-time class" if rt else "normal class"
        print(f"  replay {minutes:g} min at speed 1, {mode}: {r['chunks']} chunks, error median {r['median_ms']:.3f} "
              f"ms, p99 {r['p99_ms']:.3f} ms, max {r['max_ms']:.2f} ms, drift {r['drift_ms']:+.3f} ms (slope "
              f"{r['slope_ms']:+.3f} ms over the run), rebased {r['rebased_ms']:.1f} ms; runner + link CPU "
              f"{share:.1%} of a core", flush=True)
        row(f"replay timing error p99, speed 1, {minutes:g} min, {mode}",
            f"{r['p99_ms']:.3f} ms (drift {r['drift_ms']:+.3f} ms, CPU {share:.0%} of a core)",
            f"bare sleep-to-deadline loop {bp99:.3f} ms", f"{r['p99_ms'] / bp99:.2f}x the error",
            "<= 1.5x, no drift")


# ---------------------------------------------------------------------------------------------- main


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="48-gait campaign, 18-second replays (under 3 minutes)")
    ap.add_argument("--only", default="campaign,extraction,models,replay", help="rows to run, comma-separated")
    ap.add_argument("--replay-minutes", type=float, default=None, help="default 0.3 (--quick) or 10")
    ap.add_argument("--keep", type=Path, help="work here (kept) instead of a temporary directory")
    ap.add_argument("--campaign", type=Path, help="extract this campaign directory (default: the one recorded by "
                    "the campaign row)")
    a = ap.parse_args()
    only = set(a.only.split(","))
    tmp = None if a.keep else tempfile.TemporaryDirectory()
    work = a.keep or Path(tmp.name)  # type: ignore[union-attr]
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    print(f"bench_ratios {'--quick' if a.quick else '(full)'} on {os.cpu_count()} CPUs; {load()}", flush=True)
    campaign = a.campaign
    if "campaign" in only or ("extraction" in only and campaign is None):
        print("== campaign", flush=True)
        campaign = campaign_rows(work, a.quick)
    if "extraction" in only and campaign is not None:
        print("== extraction", flush=True)
        extraction_rows(campaign, a.quick)
    if "models" in only:
        print("== models (torch, one thread)", flush=True)
        model_rows(a.quick)
    if "replay" in only:
        print("== replay", flush=True)
        replay_rows(work, a.replay_minutes or (0.3 if a.quick else 10.0))
    print("\n| stage | project | baseline in the same run | ratio | acceptance |\n|---|---|---|---|---|")
    for r in RESULTS:
        print("| " + " | ".join(r) + " |")
    print(f"total {time.perf_counter() - t0:.0f} s; {load()}")
    if tmp is not None:
        tmp.cleanup()


if __name__ == "__main__":
    main()
