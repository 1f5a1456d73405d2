"""Adaptive campaign benchmark (issue 17): adaptive vs random vs the full table on the simulated bench; prints all.

    python tests/benchmarks/bench_adaptive.py [--fins rigid,pdms-1-10,pdms-1-20] [--seeds 5] [--family dnn]
                                              [--cache build/bench_adaptive] [--write-docs] [--short]

Per fin it measures, once, on sim://FIN?seed=1&speed=max through the real runner: the candidate table (the paper's
864 forward gaits) and an evaluation set of 500 random attainable gaits off the table, drawn from the continuous gait
space with a fixed seed (forward only, as the table: in proportion to it). Both are cached under --cache. Then each
strategy reveals measurements from the measured table (pool-based active learning): the planner asks, the pool
answers with that gait's journaled values. The simulated bench is deterministic for a given session history, and
the pool answers exactly what a measurement of that gait gave, so this is the campaign a planner runs, without
re-running the tank for every strategy and seed (the runner integration itself is tested end to end on sim://:
tests/bench/test_adaptive_campaign.py). At each learning-curve point a model of --family is trained on the gaits
revealed so far with one setting for all three strategies (TrainSettings: no paper holdout, 15 % validation for early
stopping, no test split, seed = the strategy seed, one thread) and scored (MAE) on the evaluation set.

Prints: per fin the median over seeds of thrust and power MAE against gaits measured, the full table's, the ratios
at <= 25 % of the table, the gaits random needs to reach adaptive's error, the acquisition step p95 (one core, 864
candidates) and the tank time saved from the campaign's own estimate (bench.estimate, the default template's
settings). --write-docs writes the curves (docs/campaign_adaptive.png) and the table into docs/campaign.md.
--short: 1 fin, 1 seed, a small grid and budget, a short training: the end-to-end check of `make test`.
Figures are printed, never asserted.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # one core: before numpy loads
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from bench import campaign as cp  # noqa: E402
from bench import journal as jn  # noqa: E402
from bench.calibration import nominal  # noqa: E402
from bench.estimate import duration, estimate  # noqa: E402
from bench.planner import Decision, candidates  # noqa: E402
from bench.runner import Context, Runner  # noqa: E402
from domain.gait import Gait  # noqa: E402
from domain.tables import LOWER, UPPER  # noqa: E402

FINS = ("rigid", "pdms-1-10", "pdms-1-20")
DOC = ROOT / "docs" / "campaign.md"

def png_path(family: str, table: str = "forward") -> Path:
    return ROOT / "docs" / f"campaign_adaptive_{family}{'' if table == 'forward' else '_' + table}.png"


def markers(family: str, table: str = "forward") -> tuple[str, str]:
    key = family if table == "forward" else f"{family}:{table}"
    return f"<!-- bench_adaptive:{key}:begin -->", f"<!-- bench_adaptive:{key}:end -->"

EVAL_SEED = 20260417
CPU_TIMES: list[float] = []  #: thread CPU seconds of the acquisition steps run in this process (one core's work)
#: learning-curve points as fractions of the candidate table (adaptive stops at the acceptance's 25 %)
ADAPTIVE_POINTS = (1 / 16, 1 / 8, 3 / 16, 1 / 4)
RANDOM_POINTS = (1 / 16, 1 / 8, 3 / 16, 1 / 4, 3 / 8, 1 / 2, 3 / 4)

CAMPAIGN = """[campaign]
id = "bench-adaptive-{material}-{what}"
material = "{material}"
fin_id = "bench"
operator = "bench_adaptive"
device = "sim://{material}?seed=1&speed=max"
[gait]
cycles = 10
rest_s = 0.5
settle_s = 0.2
[grid]
stroke_amplitude_deg = {stroke}
pitch_amplitude_deg = {pitch}
frequency_hz = {freq}
stroke_pitch_offset_deg = {offset}
directions = {directions}
[plan]
strategy = "adaptive"
"""
SHORT_GRID = {"stroke_amplitude_deg": [0, 25, 55], "pitch_amplitude_deg": [0, 25, 55],
              "frequency_hz": [0.75, 1.25, 2.0], "stroke_pitch_offset_deg": [-22.5, 45]}


class QuietUI:
    """The runner's UI for a benchmark: nothing on the terminal, never interrupted."""

    def start(self, total: int, done: int) -> None: ...
    def gait(self, step: cp.GaitStep, attempt: int) -> None: ...
    def advance(self, step: cp.GaitStep, state: str) -> None: ...
    def warn(self, line: str) -> None: ...
    def interrupted(self) -> str | None:
        return None
    def close(self) -> None: ...


def campaign(material: str, grid: dict[str, list[float]], what: str, twins: bool = False) -> cp.Campaign:
    """The benchmark's campaign on `grid`: forward gaits, or (twins) each forward gait and its backward twin."""
    directions = '["forward", "backward"]' if twins else '["forward"]'
    text = CAMPAIGN.format(material=material, what=what, stroke=grid["stroke_amplitude_deg"],
                           pitch=grid["pitch_amplitude_deg"], freq=grid["frequency_hz"],
                           offset=grid["stroke_pitch_offset_deg"], directions=directions)
    return cp.parse(text, f"<bench_adaptive {material} {what}>")


def run_steps(c: cp.Campaign, steps: list[cp.GaitStep], out: Path) -> None:
    """Measure `steps` on the campaign's sim:// device with the real runner into `out` (journal + one MCAP each);
    a complete directory is reused."""
    from bench.transport import DeviceUrl, open_link

    if (out / jn.JOURNAL_NAME).exists() and jn.read(out).complete:
        return
    if out.exists():
        import shutil

        shutil.rmtree(out)
    url = DeviceUrl.parse(c.device)
    runner = Runner(Context(c, out, url, nominal(), open_link, QuietUI()), None, None)  # type: ignore[arg-type]
    header = {"campaign_id": c.campaign_id, "device": c.device, "material": c.material, "total": len(steps)}
    journal = jn.Journal.create(out, header, [jn.GaitEntry(s.index, s.gait_id) for s in steps])
    runner.journal, runner.state = journal, jn.read(out)
    runner.connect()
    try:
        if runner.run(steps) != "finished" or not jn.read(out).complete:
            raise RuntimeError(f"{out}: the measuring campaign did not complete")
    finally:
        runner.disconnect()
        journal.close()


def measured_values(out: Path, steps: list[cp.GaitStep]) -> pd.DataFrame:
    """Each step's gait and measured values (analysis.planner.measure), cached as values.json in `out`."""
    from analysis.planner.measure import measure

    cache = out / "values.json"
    if cache.exists():
        return pd.DataFrame(json.loads(cache.read_text()))
    state = jn.read(out)
    rows = []
    for s in steps:
        v = measure(out / state.gaits[s.gait_id].file)
        g = s.gait
        rows.append({"gait_id": s.gait_id, "frequency_hz": g.frequency_hz, "stroke_amplitude_deg":
                     g.stroke_amplitude_deg, "pitch_amplitude_deg": g.pitch_amplitude_deg,
                     "stroke_pitch_offset_deg": g.stroke_pitch_offset_deg, "direction": int(g.direction),
                     "attainable": bool(g.attainable), **v})
    cache.write_text(json.dumps(rows))
    return pd.DataFrame(rows)


def eval_gaits(n: int, seed: int = EVAL_SEED, twins: bool = False) -> list[Gait]:
    """`n` random attainable gaits from the continuous space the table spans (Eq. 1); none on the table (a
    continuous draw meets a table value with probability 0; checked). Forward, or (twins: a table of forward gaits
    and backward twins) forward and backward alternately, half each as in the table; the same draws either way."""
    rng = np.random.Generator(np.random.PCG64(seed))
    out = []
    while len(out) < n:
        f = rng.uniform(0.75, 2.0)
        g = Gait(round(f, 4), round(rng.uniform(0, min(55.0, 97 - 30 * f)), 3),
                 round(rng.uniform(0, min(55.0, 75 - 26 * f)), 3), round(rng.uniform(-22.5, 45.0), 3),
                 len(out) % 2 if twins else 0)
        if g.attainable and g.frequency_hz not in cp.PAPER_GRID["frequency_hz"]:
            out.append(g)
    return out


def parts(twins: bool) -> tuple[str, str]:
    """The cache folders (under --cache/FIN) of the candidate table and the evaluation set."""
    return ("table_twins", "eval_twins") if twins else ("table", "eval")


def pool(material: str, cache: Path, grid: dict[str, list[float]], n_eval: int,
         twins: bool) -> tuple[cp.Campaign, pd.DataFrame, pd.DataFrame, float]:
    """The fin's measured candidate table and evaluation set (measured once, cached), and the wall seconds."""
    t0 = time.perf_counter()
    table_part, eval_part = parts(twins)
    c = campaign(material, grid, "table", twins)
    steps = candidates(cp.plan(c))
    run_steps(c, steps, cache / material / table_part)
    table = measured_values(cache / material / table_part, steps)
    e = campaign(material, grid, "eval", twins)
    eval_steps = [cp.GaitStep(i, g, g, g.attainable, "run", "run")
                  for i, g in enumerate(eval_gaits(n_eval, twins=twins))]
    run_steps(e, eval_steps, cache / material / eval_part)
    builds = {part: firmware_builds(cache / material / part) for part in (table_part, eval_part)}
    if len(builds[table_part] | builds[eval_part]) != 1:  # a plant rebuilt between the two: the pool does not compare
        raise SystemExit(f"{material}: the table and the evaluation set were measured on different fin-sim builds "
                         f"({builds}); measure both on one build (a fresh --cache, the tree not rebuilt meanwhile)")
    return c, table, measured_values(cache / material / eval_part, eval_steps), time.perf_counter() - t0


def firmware_builds(out: Path) -> set[str]:
    """The fin-sim builds a measured directory's recordings name (every 25th recording read)."""
    from domain.recording.reader import read_recording

    files = sorted(out.glob("*.mcap"))
    return {str(read_recording(f).metadata.get("firmware_build_id")) for f in files[::25] + files[-1:]}


def adaptive_sequence(c: cp.Campaign, table: pd.DataFrame, budget: int, seed: int,
                      seed_gaits: int) -> tuple[list[int], list[float], list[cp.GaitStep]]:
    """The adaptive planner's choices (table row positions) against the pool, and each ask's seconds."""
    from analysis.planner.strategy import AdaptivePlanner

    c = dataclasses.replace(c, plan_seed=seed, plan_budget_gaits=budget, plan_seed_gaits=seed_gaits)
    steps = candidates(cp.plan(c))
    planner = AdaptivePlanner(c, steps)
    values = table.to_dict("records")
    order, times, cpu = [], [], []
    while True:
        t0, c0 = time.perf_counter(), time.thread_time()
        d = planner.ask()
        dt, dc = time.perf_counter() - t0, time.thread_time() - c0
        if not isinstance(d, Decision):
            CPU_TIMES.extend(cpu)
            return order, times, [steps[i] for i in order]
        if d.phase == "acquire":
            times.append(dt)
            cpu.append(dc)
        pos = planner.pos[d.step.gait_id]
        planner.tell_values(d.step, {k: values[pos][k] for k in ("thrust_n", "thrust_n_se", "power_w",
                                                                 "power_w_se")})
        order.append(pos)


def random_sequence(c: cp.Campaign, n: int, seed: int) -> list[int]:
    """The random planner's order (analysis.planner.strategy.RandomPlanner: PCG64(seed) permutation)."""
    from analysis.planner.strategy import RandomPlanner

    c = dataclasses.replace(c, plan_seed=seed)
    return [int(p) for p in RandomPlanner(c, candidates(cp.plan(c))).order[:n]]


def score(material: str, train_rows: pd.DataFrame, evaluation: pd.DataFrame, family: str, seed: int,
          max_epochs: int | None) -> tuple[float, float]:
    """Train `family` on `train_rows` (one setting for every strategy) and return its (thrust, power) MAE on the
    evaluation set."""
    from analysis.models.data import MaterialData
    from analysis.models.training import TrainSettings, mae, train

    g = train_rows.rename(columns={"thrust_n_se": "_a", "power_w_se": "_b"}).copy()
    g["thrust_std_n"], g["power_std_w"] = g["_a"] * np.sqrt(g["cycles_used"]), g["_b"] * np.sqrt(g["cycles_used"])
    g["material"] = material
    data = MaterialData(Path("."), material, g.reset_index(drop=True), "", {})
    s = TrainSettings(seed=seed, holdout=False, test_fraction=0.0, val_fraction=0.15, cal_scheme="none", threads=1,
                      device="cpu", max_epochs=max_epochs)
    model, _ = train(data, family, s, progress=False)
    cols = ["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg", "direction"]
    m = mae(model, evaluation[cols].to_numpy(np.float64), evaluation[["thrust_n", "power_w"]].to_numpy(np.float64))
    return m["thrust_mae_n"], m["power_mae_w"]


def gp_score(train_rows: pd.DataFrame, evaluation: pd.DataFrame) -> tuple[float, float]:
    """The planner's own surrogate (analysis.planner.gp, fitted afresh) as a model: (thrust, power) MAE on the
    evaluation set; a second family beside --family, the same for every strategy."""
    from analysis.planner.gp import GP

    cols = ["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg"]
    lo, hi = np.array(LOWER), np.array(UPPER)
    x = (train_rows[cols].to_numpy(np.float64) - lo) / (hi - lo)
    xe = (evaluation[cols].to_numpy(np.float64) - lo) / (hi - lo)
    d, de = train_rows["direction"].to_numpy(int), evaluation["direction"].to_numpy(int)
    out = []
    for o in ("thrust_n", "power_w"):
        gp = GP(None, len(set(d.tolist())) > 1).fit(x, d, train_rows[o].to_numpy(), train_rows[f"{o}_se"].to_numpy())
        out.append(float(np.abs(gp.predict(xe, de)[0] - evaluation[o].to_numpy()).mean()))
    return out[0], out[1]


def dense_step(material: str, cache: Path, twins: bool, measured: int = 215) -> dict[str, float]:
    """One acquisition step with the paper's dense grid (448,448 gaits) as the candidates, after `measured` gaits
    (the seed design, then random candidates) whose values come from GPs fitted on the fin's measured table (a
    smooth stand-in truth: only the timing is the point). Returns the seconds of set-up and of the step."""
    from analysis.planner.gp import GP
    from analysis.planner.strategy import AdaptivePlanner
    from domain.tables import GRID_AMPLITUDES_DEG, GRID_FREQUENCIES_HZ, GRID_OFFSETS_DEG

    grid = {"stroke_amplitude_deg": list(GRID_AMPLITUDES_DEG), "pitch_amplitude_deg": list(GRID_AMPLITUDES_DEG),
            "frequency_hz": list(GRID_FREQUENCIES_HZ), "stroke_pitch_offset_deg": list(GRID_OFFSETS_DEG)}
    t0 = time.perf_counter()
    c = dataclasses.replace(campaign(material, grid, "dense"), plan_seed_gaits=24, plan_budget_gaits=10**6)
    steps = candidates(cp.plan(c))
    planner = AdaptivePlanner(c, steps)
    setup_s = time.perf_counter() - t0
    table = pd.DataFrame(json.loads((cache / material / parts(twins)[0] / "values.json").read_text()))
    table = table[table.direction == 0]  # the dense grid is forward, as domain.tables.dense_grid
    cols = ["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg"]
    x = (table[cols].to_numpy(np.float64) - LOWER) / (UPPER - LOWER)
    truth = {o: GP(None, False).fit(x, np.zeros(len(x), int), table[o].to_numpy(), table[f"{o}_se"].to_numpy())
             for o in ("thrust_n", "power_w")}
    se = {o: float(table[f"{o}_se"].median()) for o in truth}
    rng = np.random.Generator(np.random.PCG64(0))
    for i in range(measured):
        pos = planner.seed_point() if i < 24 else int(rng.choice(planner.available()))
        xs = planner.x[[pos]]  # the dense grid spans the table's box: the same normalisation
        values = {}
        for o, gp in truth.items():
            values[o], values[f"{o}_se"] = float(gp.predict(xs, np.zeros(1, int))[0][0]), se[o]
        planner.tell_values(steps[pos], values)
    t0, c0 = time.perf_counter(), time.thread_time()
    d = planner.ask()
    step_s, step_cpu = time.perf_counter() - t0, time.thread_time() - c0
    assert isinstance(d, Decision)
    return {"candidates": len(steps), "measured": measured, "setup_s": setup_s, "step_s": step_s,
            "step_cpu_s": step_cpu}


def twin_noise(table: pd.DataFrame) -> dict[str, float]:
    """The run-to-run noise of one measured gait, from the table's twins: a backward twin on this plant mirrors its
    forward gait (thrust T_b = -T_f, power P_b = P_f, firmware/sim/README.md), so std(T_f + T_b) / sqrt(2) is one
    measurement's thrust noise (an upper bound: any real asymmetry adds to it), std(P_f - P_b) / sqrt(2) its power
    noise; and the MAE a perfect model would still score against one noisy measurement, sqrt(2 / pi) x that
    (normal noise). {} without twins."""
    key = ["frequency_hz", "stroke_amplitude_deg", "pitch_amplitude_deg", "stroke_pitch_offset_deg"]
    f, b = table[table.direction == 0], table[table.direction == 1]
    if not len(b):
        return {}
    m = f.merge(b, on=key, suffixes=("_f", "_b"))
    t = float((m.thrust_n_f + m.thrust_n_b).std() / math.sqrt(2))
    p = float((m.power_w_f - m.power_w_b).std() / math.sqrt(2))
    k = math.sqrt(2 / math.pi)
    return {"thrust_n": t, "power_w": p, "thrust_floor": k * t, "power_floor": k * p, "pairs": len(m)}


def reach(curve: list[tuple[int, float]], target: float) -> float:
    """The gaits at which a learning curve (n, error; n ascending) first reaches `target` (linear between points;
    inf if never)."""
    for (n0, e0), (n1, e1) in zip(curve, curve[1:], strict=False):
        if e0 <= target:
            return float(n0)
        if e1 <= target:
            return n0 + (n1 - n0) * (e0 - target) / (e0 - e1)
    return float(curve[-1][0]) if curve and curve[-1][1] <= target else math.inf


def tank_time(material: str, table_steps: list[cp.GaitStep], chosen: list[cp.GaitStep]) -> tuple[float, float]:
    """(full table, chosen gaits) device seconds under the default template's settings (bench.estimate)."""
    from bench.cli_campaign import template_text

    c = dataclasses.replace(cp.parse(template_text(), "template.toml"), material=material)
    return estimate(c, table_steps).device_s, estimate(c, chosen).device_s


def run_seed(args: argparse.Namespace, fin: str, c: cp.Campaign, table: pd.DataFrame, evaluation: pd.DataFrame,
             steps: list[cp.GaitStep], budget: int, tag: str, seed: int, a_points: list[int], r_points: list[int],
             full_gp: tuple[float, float] | None) -> tuple[dict, tuple[float, float] | None]:
    """One seed: the adaptive sequence (cached), the random order, and every strategy's curve points scored."""
    t0 = time.perf_counter()
    n_table = len(table)
    seq_cache = args.cache / fin / f"adaptive_{tag}_seed{seed}_{budget}.json"
    if seq_cache.exists() and not args.short:
        order, times, *rest = json.loads(seq_cache.read_text())
        cpu = rest[0] if rest else []  # older caches kept no CPU times
        chosen = [steps[i] for i in order]
    else:
        order, times, chosen = adaptive_sequence(c, table, budget, seed, args.seed_gaits)
        cpu = CPU_TIMES[-len(times):] if times else []
        seq_cache.write_text(json.dumps([order, times, cpu]))
    full_s, chosen_s = tank_time(fin, steps, chosen)
    print(f"  seed {seed}: adaptive {len(order)} gaits chosen in {time.perf_counter() - t0:.0f} s "
          f"(acquisition p95 {np.percentile(times, 95) if times else float('nan'):.3f} s)", flush=True)
    r_order = random_sequence(c, n_table, seed)
    rows = []
    for name, seq, points in (("adaptive", order, a_points), ("random", r_order, r_points),
                              ("full", list(range(n_table)), [n_table])):
        for n in points:
            if name == "full" and full_gp is not None:  # the GP's fit does not depend on the seed
                gt, gp = full_gp
            else:
                gt, gp = gp_score(table.iloc[seq[:n]], evaluation)
                full_gp = (gt, gp) if name == "full" else full_gp
            t, p = (gt, gp) if args.family == "gp" else score(fin, table.iloc[seq[:n]], evaluation, args.family,
                                                              seed, args.max_epochs)
            rows.append({"seed": seed, "strategy": name, "n": n, "thrust_mae_n": t, "power_mae_w": p,
                         "gp_thrust_mae_n": gt, "gp_power_mae_w": gp})
            print(f"    {name:8} n={n:4d}  {args.family}: thrust MAE {t:.4f} N  power MAE {p:.4f} W;  "
                  f"gp: {gt:.4f} N  {gp:.4f} W", flush=True)
    return {"rows": rows, "saved": [full_s, chosen_s], "times": times, "cpu": cpu}, full_gp


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fins", default=",".join(FINS))
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--family", default="dnn", help="a model family, or gp: the planner's surrogate as the model")
    ap.add_argument("--max-epochs", type=int, default=None, help="cap the family's epochs (default: its own)")
    ap.add_argument("--eval", type=int, default=500, help="evaluation gaits")
    ap.add_argument("--seed-gaits", type=int, default=24)
    ap.add_argument("--cache", type=Path, default=ROOT / "build" / "bench_adaptive")
    ap.add_argument("--out", type=Path, default=None, help="results.json here (default: the cache)")
    ap.add_argument("--write-docs", action="store_true")
    ap.add_argument("--table", choices=("twins", "forward"), default="twins",
                    help="candidates: the paper's 864 gaits and their backward twins (1,728, the issue's default), "
                         "or the 864 forward gaits")
    ap.add_argument("--short", action="store_true",
                    help="1 fin, 1 seed, a 54-gait forward table, 40 evaluation gaits")
    ap.add_argument("--dense", action="store_true", help="time one step with the 448,448-gait dense grid as candidates")
    ap.add_argument("--cached-only", action="store_true",
                    help="use the seeds already scored (cached per seed) and compute nothing new")
    ap.add_argument("--pool-only", action="store_true", help="only measure (and cache) the tables and evaluation sets")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    grid = {k: list(v) for k, v in cp.PAPER_GRID.items()}
    fins = args.fins.split(",")
    if args.short:
        grid, fins, args.seeds, args.eval, args.seed_gaits = SHORT_GRID, fins[:1], 1, 40, 6
        args.table = "forward"
        args.max_epochs = args.max_epochs or 200
    out = args.out or args.cache
    if args.dense:
        r = dense_step(fins[0], args.cache, args.table == "twins")
        print(f"dense grid: one acquisition step over {r['candidates']:,} candidates after {r['measured']} gaits: "
              f"{r['step_s']:.1f} s wall, {r['step_cpu_s']:.1f} s CPU (set-up: plan and planner "
              f"{r['setup_s']:.1f} s, once per campaign); load average "
              f"{os.getloadavg()[0]:.2f}")
        return
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    results: dict[str, dict] = {}
    all_times: list[float] = []
    for fin in fins:
        c, table, evaluation, pool_s = pool(fin, args.cache, grid, args.eval, args.table == "twins")
        if args.pool_only:
            print(f"{fin}: {len(table)} + {len(evaluation)} gaits measured ({pool_s:.0f} s)", flush=True)
            continue
        n_table = len(table)
        print(f"== {fin}: table {n_table} gaits, evaluation {len(evaluation)} gaits (measured on sim:// or cached: "
              f"{pool_s:.0f} s)", flush=True)
        budget = math.ceil(n_table / 4)
        tag = f"{args.table}_{args.seed_gaits}"
        fin_cache = (args.cache / fin / f"results_{args.family}_{args.seeds}_{args.max_epochs}_{args.eval}_"
                                        f"{tag}.json")
        floor = twin_noise(table)
        if floor:
            print(f"  measurement noise from the twins (upper bound): thrust {floor['thrust_n']:.4f} N, power "
                  f"{floor['power_w']:.4f} W per gait; an evaluation MAE floor of {floor['thrust_floor']:.4f} N / "
                  f"{floor['power_floor']:.4f} W", flush=True)
        if fin_cache.exists() and not args.short:
            results[fin] = {**json.loads(fin_cache.read_text()), "twin_noise": floor}
            print(f"  results cached in {fin_cache}", flush=True)
            continue
        a_points = sorted({max(args.seed_gaits, math.ceil(f * n_table)) for f in ADAPTIVE_POINTS} | {budget})
        r_points = sorted({max(args.seed_gaits, math.ceil(f * n_table)) for f in RANDOM_POINTS})
        rows, saved, times_fin = [], [], []
        full_gp: tuple[float, float] | None = None
        cpu_fin: list[float] = []
        steps = candidates(cp.plan(c))
        for seed in range(args.seeds):
            seed_cache = args.cache / fin / (f"scores_{args.family}_{args.max_epochs}_{args.eval}_{tag}_seed{seed}"
                                             ".json")
            if seed_cache.exists() and not args.short:  # this seed's curves, from an earlier (interrupted) run
                got = json.loads(seed_cache.read_text())
            elif args.cached_only:
                print(f"  seed {seed} and later: not cached, left out (--cached-only)", flush=True)
                break
            else:
                got, full_gp = run_seed(args, fin, c, table, evaluation, steps, budget, tag, seed, a_points,
                                        r_points, full_gp)
                if not args.short:
                    seed_cache.write_text(json.dumps(got))
            rows += got["rows"]
            saved.append(got["saved"])
            times_fin += got["times"]
            cpu_fin += got["cpu"]
        if not saved:
            print(f"  {fin}: no seed scored yet, left out", flush=True)
            continue
        results[fin] = {"n_table": n_table, "budget": budget, "rows": rows, "saved": saved, "acquisition_s": times_fin,
                        "acquisition_cpu_s": cpu_fin, "twin_noise": floor}
        if len(saved) == args.seeds and not args.short:
            fin_cache.write_text(json.dumps(results[fin]))
    if args.pool_only:
        return
    all_times = [t for r in results.values() for t in r["acquisition_s"]]
    cpu_times = [t for r in results.values() for t in r.get("acquisition_cpu_s", [])]
    summary = summarise(results, all_times, cpu_times)
    (out / "results.json").write_text(json.dumps({"results": results, "summary": summary,
                                                  "acquisition_s": all_times}, indent=1))
    print_summary(summary)
    print(f"total {time.perf_counter() - t_start:.0f} s; load average {os.getloadavg()[0]:.2f}")
    if args.write_docs:
        plot(results, png_path(args.family, args.table))
        write_doc(summary, args)


def medians(rows: list[dict], strategy: str, key: str) -> list[tuple[int, float]]:
    df = pd.DataFrame(rows)
    d = df[df.strategy == strategy].groupby("n")[key].median()
    return [(int(n), float(v)) for n, v in d.items()]


def summarise(results: dict[str, dict], times: list[float], cpu: list[float]) -> dict:
    out: dict = {"acquisition_p95_s": float(np.percentile(times, 95)) if times else math.nan,
                 "acquisition_cpu_p95_s": float(np.percentile(cpu, 95)) if cpu else math.nan, "cpu_steps": len(cpu),
                 "acquisition_max_s": float(max(times)) if times else math.nan, "steps": len(times), "fins": {}}
    for fin, r in results.items():
        full_t = medians(r["rows"], "full", "thrust_mae_n")[0][1]
        full_p = medians(r["rows"], "full", "power_mae_w")[0][1]
        a_t, a_p = dict(medians(r["rows"], "adaptive", "thrust_mae_n")), dict(medians(r["rows"], "adaptive",
                                                                                       "power_mae_w"))
        b = r["budget"]
        rt, rp = medians(r["rows"], "random", "thrust_mae_n"), medians(r["rows"], "random", "power_mae_w")
        full_s = float(np.median([s[0] for s in r["saved"]]))
        chosen_s = float(np.median([s[1] for s in r["saved"]]))
        out["fins"][fin] = {
            "n_table": r["n_table"], "budget": b, "seeds": len(r["saved"]), "full_thrust": full_t, "full_power": full_p,
            "adaptive_thrust": a_t[b], "adaptive_power": a_p[b],
            "ratio_thrust": a_t[b] / full_t, "ratio_power": a_p[b] / full_p,
            "random_reach_thrust": reach(rt + [(r["n_table"], full_t)], a_t[b]),
            "random_reach_power": reach(rp + [(r["n_table"], full_p)], a_p[b]),
            "random_at_budget_thrust": dict(rt)[b], "random_at_budget_power": dict(rp)[b],
            "full_tank_s": full_s, "adaptive_tank_s": chosen_s, "twin_noise": r.get("twin_noise") or {}}
    return out


def print_summary(s: dict) -> None:
    print(f"acquisition step: p95 {s['acquisition_p95_s']:.3f} s wall, max {s['acquisition_max_s']:.3f} s over "
          f"{s['steps']} steps (one thread); thread CPU p95 {s['acquisition_cpu_p95_s']:.3f} s over "
          f"{s['cpu_steps']} steps")
    for fin, f in s["fins"].items():
        print(f"{fin} ({f['seeds']} seeds): full table ({f['n_table']}) thrust {f['full_thrust']:.4f} N power "
              f"{f['full_power']:.4f} W; "
              f"adaptive at {f['budget']} thrust {f['adaptive_thrust']:.4f} N ({f['ratio_thrust']:.2f}x) power "
              f"{f['adaptive_power']:.4f} W ({f['ratio_power']:.2f}x); random reaches that at "
              f"{f['random_reach_thrust']:.0f} (thrust) / {f['random_reach_power']:.0f} (power) gaits; tank time "
              f"{duration(f['full_tank_s'])} -> {duration(f['adaptive_tank_s'])} "
              f"(saved {duration(f['full_tank_s'] - f['adaptive_tank_s'])})")


def plot(results: dict[str, dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(results), figsize=(4.2 * len(results), 6.4), squeeze=False)
    for j, (fin, r) in enumerate(results.items()):
        for i, (key, unit) in enumerate((("thrust_mae_n", "N"), ("power_mae_w", "W"))):
            ax = axes[i][j]
            df = pd.DataFrame(r["rows"])
            for name, style in (("adaptive", "o-"), ("random", "s--")):
                d = df[df.strategy == name]
                med = d.groupby("n")[key].median()
                ax.plot(med.index, med.values, style, label=f"{name} (median of {d.seed.nunique()})")
                lo, hi = d.groupby("n")[key].min(), d.groupby("n")[key].max()
                ax.fill_between(med.index, lo.values, hi.values, alpha=0.15)
            full = df[df.strategy == "full"][key].median()
            ax.axhline(full, color="k", lw=1, label=f"full table ({r['n_table']})")
            ax.axhline(1.1 * full, color="k", lw=0.8, ls=":", label="1.10 x full")
            ax.axvline(r["budget"], color="grey", lw=0.8, ls="-.")
            ax.set_yscale("log")
            ax.set_xlabel("gaits measured")
            ax.set_ylabel(f"{key.split('_')[0]} MAE ({unit}), evaluation set")
            ax.set_title(fin)
            if i == 0 and j == 0:
                ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def write_doc(s: dict, args: argparse.Namespace) -> None:
    begin, end = markers(args.family, args.table)
    lines = [begin, "", f"Measured by `python tests/benchmarks/bench_adaptive.py --family {args.family} --fins "
             f"{args.fins} --table {args.table} --write-docs` (up to {args.seeds} seeds, family `{args.family}`, "
             f"{args.eval} evaluation gaits; "
             f"a shared 2-core machine, load average {os.getloadavg()[0]:.1f} as this table was written; the seeds' "
             "runs print their own). Medians over seeds; MAE on the "
             "evaluation set; `random reaches` is the gaits at which "
             "random's median curve first reaches adaptive's error at the budget (linear between curve points; the "
             "full table closes each curve). Tank time: bench.estimate with the default template's settings.", "",
             "| fin | full table: thrust / power MAE | adaptive at 25 %: thrust / power MAE | ratio to full | "
             "random at 25 % | random reaches (thrust / power) | tank time full -> adaptive (saved) |",
             "|---|---|---|---|---|---|---|"]
    for fin, f in s["fins"].items():
        lines.append(f"| {fin} ({f['seeds']} seeds) | {f['full_thrust']:.4f} N / {f['full_power']:.4f} W "
                     f"({f['n_table']} gaits) | "
                     f"{f['adaptive_thrust']:.4f} N / {f['adaptive_power']:.4f} W ({f['budget']} gaits) | "
                     f"{f['ratio_thrust']:.2f}x / {f['ratio_power']:.2f}x | {f['random_at_budget_thrust']:.4f} N / "
                     f"{f['random_at_budget_power']:.4f} W | {f['random_reach_thrust']:.0f} / "
                     f"{f['random_reach_power']:.0f} gaits | {duration(f['full_tank_s'])} -> "
                     f"{duration(f['adaptive_tank_s'])} ({duration(f['full_tank_s'] - f['adaptive_tank_s'])}) |")
    floors = [f"{fin} {f['twin_noise']['thrust_floor']:.4f} N / {f['twin_noise']['power_floor']:.4f} W"
              for fin, f in s["fins"].items() if f["twin_noise"]]
    if floors:
        lines += ["", "The evaluation set's own noise: a perfect model would still score an MAE of about "
                  + ", ".join(floors) + " (thrust / power) against these single measurements (bench_adaptive."
                  "twin_noise: the run-to-run noise from the table's twins, an upper bound, times sqrt(2 / pi))."]
    cpu = (f"; thread CPU time p95 {s['acquisition_cpu_p95_s']:.3f} s over {s['cpu_steps']} steps" if s["cpu_steps"]
           else " (the sequences were cached by an earlier run: its CPU times are in that run's table)")
    n_cands = sorted({f["n_table"] for f in s["fins"].values()})
    lines += ["", f"Acquisition step (fit + integrated variance reduction over {' / '.join(map(str, n_cands))} "
              "candidates, one thread): p95 "
              f"{s['acquisition_p95_s']:.3f} s wall, max {s['acquisition_max_s']:.3f} s over {s['steps']} steps "
              f"on the loaded machine{cpu}.", "",
              f"![learning curves, {args.family}, {args.table} table]({png_path(args.family, args.table).name})", "",
              end]
    text = DOC.read_text()
    block = "\n".join(lines)
    if begin in text and end in text:
        text = text[:text.index(begin)] + block + text[text.index(end) + len(end):]
    else:
        text = text.rstrip("\n") + "\n\n" + block + "\n"
    DOC.write_text(text)


if __name__ == "__main__":
    main()
