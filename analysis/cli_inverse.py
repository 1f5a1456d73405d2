"""`finbench inverse`, `finbench closed-loop` and `finbench sweep`: the inverse gait selector from the command line."""

from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path

import click
import numpy as np

from analysis.cli_models import THREADS
from analysis.inverse.losses import DEFAULT_STEPS, StepSizes, Weights
from analysis.inverse.search import ALGORITHMS

_MODELS_HELP = "'analytic' (the closed-form stand-in) or a MODELS directory written by the model training"


def _parse(kind: type, text: str) -> object:
    try:
        return kind.parse(text)  # type: ignore[attr-defined]
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


def _gait(text: str) -> np.ndarray:
    parts = text.split(",")
    if len(parts) not in (4, 5):
        raise click.BadParameter(f"gait must be F,STROKE,PITCH,OFFSET[,DIRECTION], got {text!r}",
                                 param_hint="--current")
    try:
        values = [float(p) for p in parts] + ([0.0] if len(parts) == 4 else [])
    except ValueError:
        raise click.BadParameter(f"gait must be numbers F,STROKE,PITCH,OFFSET[,DIRECTION], got {text!r}",
                                 param_hint="--current") from None
    if values[4] not in (0.0, 1.0):
        raise click.BadParameter("direction must be 0 (forward) or 1 (backward)", param_hint="--current")
    if not all(math.isfinite(v) for v in values):
        raise click.BadParameter(f"gait values must be finite numbers, got {text!r}", param_hint="--current")
    from domain.tables import LOWER, UPPER  # the box the search spans (analysis.inverse.space)

    for name, unit, v, lo, hi in zip(_GAIT_NAMES, _GAIT_UNITS, values, LOWER, UPPER, strict=False):
        if not lo <= v <= hi:
            box = ", ".join(f"{n} {a:g}..{b:g} {u}" for n, u, a, b in zip(_GAIT_NAMES, _GAIT_UNITS, LOWER, UPPER,
                                                                           strict=False))
            raise click.BadParameter(f"{name} {v:g} {unit} in {text!r} is outside the gait box ({box}); give a "
                                     "gait inside it", param_hint="--current")
    return np.array(values)


_GAIT_NAMES = ("frequency", "stroke", "pitch", "offset")
_GAIT_UNITS = ("Hz", "deg", "deg", "deg")


#: the largest thrust request (N) accepted: far beyond what any fin of the bench gives (about 1 N), so a larger
#: one is a typo (1e308, a value in mN) and not a request the search could meet
MAX_TARGET_N = 100.0


def _finite_target(target: float) -> float:
    if not math.isfinite(target) or abs(target) > MAX_TARGET_N:
        raise click.BadParameter(f"the thrust request must be a finite number of N with |target| <= "
                                 f"{MAX_TARGET_N:g} N (a fin gives about 1 N), got {target:g}", param_hint="--target")
    return target


def _risk(risk: float, max_spread: float | None, max_power: float | None):  # type: ignore[no-untyped-def]
    from analysis.inverse.risk import Risk

    try:
        return Risk(risk, math.inf if max_spread is None else max_spread, math.inf if max_power is None else max_power)
    except ValueError as exc:
        raise click.BadParameter(str(exc)) from None


def _selector(models: str, material: str, family: str, algorithm: str, steps: StepSizes, objective: str = "thrust",
              risk: object = None, threads: int = 1):  # type: ignore[no-untyped-def]
    """(model, Selector, note): the note (None or one line) says a power ceiling is judged on the mean of a model
    without intervals; the caller prints it once the command has succeeded (a failure stays one line)."""
    from analysis.inverse.forward import load_forward_model
    from analysis.inverse.risk import NoIntervals, check_intervals
    from analysis.inverse.search import Selector
    from analysis.inverse.threads import decision_threads

    try:
        model = load_forward_model(models, material, family)
    except (RuntimeError, ValueError, OSError) as exc:
        raise click.ClickException(f"{models} ({material}, {family}): {exc}") from None
    note = None
    if risk is not None:  # before any search: on a model without intervals --risk/--max-spread would change nothing
        name = f"analytic ({material})" if models == "analytic" else f"{models} ({material}, {family})"
        try:
            note = check_intervals(model, risk, name)  # type: ignore[arg-type]
        except NoIntervals as exc:
            raise click.ClickException(str(exc)) from None
    try:
        # one decision's small batches: extra BLAS or torch threads only contend (docs/inverse.md, "Threads")
        decision_threads(threads)
        return model, Selector(model, algorithm, steps, objective=objective,  # (checks the model's predictions)
                               risk=risk), note  # type: ignore[arg-type]
    except (RuntimeError, ValueError, OSError) as exc:
        raise click.ClickException(f"{models} ({material}, {family}): {exc}") from None


def _untrained(sel: object, target: float, models: str, material: str, family: str) -> None:
    """Refuse, in one line, a request that only gaits of an untrained direction could meet."""
    directions = sel.directions  # type: ignore[attr-defined]
    need = 1 if target < 0 else 0
    if need not in directions:
        have = "forward" if directions == (0,) else "backward"
        raise click.ClickException(
            f"--target {target:+g} N needs {'backward' if need else 'forward'} gaits, and the {material} {family} "
            f"models under {models} were trained on {have} gaits only (their card: directions {list(directions)}); "
            "record backward twins (grid.directions = [\"forward\", \"backward\"], docs/campaign.md) and retrain")


common = [
    click.option("--material", default="pdms-1-10", show_default=True, help="fin material of the models"),
    click.option("--family", default="dnn", show_default=True, help="forward-model family under MODELS"),
    click.option("--algorithm", type=click.Choice(ALGORITHMS), default="gps", show_default=True),
    click.option("--steps", default="0.25,10,10,22.5", show_default=True,
                 help="equivalent step sizes s_i: Hz, deg, deg, deg (Eq. loss3)"),
    click.option("--risk", "risk", type=float, default=0.0, show_default=True,
                 help="kappa: sigma units added to L_T and to the power (|T*-T| + kappa sigma_T, P + kappa sigma_P)"),
    click.option("--max-spread", type=float, default=None, help="exclude gaits whose thrust sigma exceeds this (N)"),
    click.option("--max-power", type=float, default=None,
                 help="power ceiling (W) judged on the 90 % upper bound: no gait predicted to exceed it is chosen"),
    click.option("--threads", type=THREADS, default=1, show_default=True,
                 help="torch intra-op threads per decision (numpy's BLAS always gets one)"),
]


def _common(f):  # type: ignore[no-untyped-def]
    for opt in reversed(common):
        f = opt(f)
    return f


@click.command()
@click.argument("models")
@click.option("--current", required=True, help="current gait F,STROKE,PITCH,OFFSET[,DIRECTION]")
@click.option("--target", type=float, required=True, help="thrust request (N); negative flaps backwards")
@click.option("--weights", default="0.8,0,0.2", show_default=True, help="w_T,w_K,w_P summing to 1")
@click.option("--objective", type=click.Choice(["thrust", "eta"]), default="thrust", show_default=True,
              help="thrust term: L_T (Eq. loss2) or L_eta (Eq. lossfom, v = 1 m/s)")
@click.option("--json", "as_json", is_flag=True, help="one JSON object instead of text")
@_common
def inverse(models: str, current: str, target: float, weights: str, objective: str, as_json: bool, material: str,
            family: str, algorithm: str, steps: str, risk: float, max_spread: float | None, max_power: float | None,
            threads: int) -> None:
    """Pick the next gait for a thrust request (MODELS: 'analytic' or a MODELS directory)."""
    from analysis.inverse.risk import NoFeasibleGait

    w = _parse(Weights, weights)
    _finite_target(target)
    now = _gait(current)  # before the model loads: a bad request is refused at once
    _, sel, note = _selector(models, material, family, algorithm, _parse(StepSizes, steps), objective,  # type: ignore
                       _risk(risk, max_spread, max_power), threads)
    _untrained(sel, target, models, material, family)
    t0 = time.perf_counter()
    try:
        res = sel.select(now, target, w)  # type: ignore[arg-type]
    except NoFeasibleGait as exc:
        raise click.ClickException(f"{exc} ({note[len('note: '):]})" if note else str(exc)) from None
    ms = 1e3 * (time.perf_counter() - t0)
    if note:
        click.echo(note, err=True)
    (t_lo, t_hi), (p_lo, p_hi) = res.interval()
    g = res.gait
    out = {"gait": {"frequency_hz": g[0], "stroke_amplitude_deg": g[1], "pitch_amplitude_deg": g[2],
                    "stroke_pitch_offset_deg": g[3], "direction": int(g[4])},
           "predicted_thrust_n": res.thrust_n, "predicted_power_w": res.power_w, "loss_thrust_n": res.loss_thrust,
           "loss_kinematic": res.loss_kinematic, "loss_power_w": res.loss_power, "loss": res.loss,
           "evaluations": res.evaluations, "model_calls": res.model_calls, "search_ms": ms, "algorithm": algorithm,
           "inside_domain": res.inside, "thrust_interval_n": [t_lo, t_hi], "power_interval_w": [p_lo, p_hi],
           "risk": risk}
    if res.power_w < 0:
        click.echo(f"warning: the {family} model predicts negative power ({res.power_w:.3f} W) for this gait: it "
                   "extrapolates here and the power term rewards that; prefer a better-fitting family "
                   "(`finbench evaluate` compares them)", err=True)
    if as_json:
        click.echo(json.dumps(out))
        return
    click.echo(f"gait      f {g[0]:.3f} Hz  stroke {g[1]:.2f} deg  pitch {g[2]:.2f} deg  offset {g[3]:.2f} deg  "
               f"{'backward' if g[4] else 'forward'}")
    if res.thrust_sigma_n or res.power_sigma_w:
        click.echo(f"predicted thrust {res.thrust_n:+.4f} N (90 %: {t_lo:+.4f} .. {t_hi:+.4f})  power "
                   f"{res.power_w:.4f} W (90 %: {p_lo:.4f} .. {p_hi:.4f})")
    else:
        click.echo(f"predicted thrust {res.thrust_n:+.4f} N  power {res.power_w:.4f} W  (no interval: this model "
                   "gives none)")
    click.echo(f"domain    {'inside' if res.inside else 'OUTSIDE'} the models' validity domain "
               f"(trained directions: {', '.join('backward' if d else 'forward' for d in sel.directions)})")
    click.echo(f"losses    L_T {res.loss_thrust:.4f} N  L_K {res.loss_kinematic:.4f}  L_P {res.loss_power:.4f} W  "
               f"L {res.loss:.4f}")
    click.echo(f"search    {algorithm}: {ms:.2f} ms, {res.evaluations} gaits in {res.model_calls} model calls")


def _refuse_data_directory(out_dir: str, command: str) -> None:
    """Refuse an --out that is, or lies inside, a campaign directory (it holds a journal) or a dataset directory:
    nothing of theirs is mixed with a run's files."""
    from bench.outputs import data_directory

    inside = data_directory(Path(out_dir) / "_")  # the folder itself and every folder above it
    if inside is not None:
        kind, where = inside
        what = "is" if Path(out_dir).resolve() == where.resolve() else "is inside"
        raise click.ClickException(f"--out {out_dir} {what} the {kind} directory {where}: {command} writes nothing "
                                   "there (nothing was written); give an --out outside it")


def _check_device_material(device: str, material: str) -> None:
    """Refuse a device URL that names another fin material than --material (the selector's models'): sim:// and
    qemu:// name it, a replay:// recording may have recorded it."""
    from bench.transport import DeviceUrl, TransportError

    try:
        url = DeviceUrl.parse(device)
    except TransportError as exc:
        raise click.ClickException(f"--device {device}: {exc}") from None
    named: str | None = None
    if url.scheme == "sim":
        from bench.transport.sim import sim_material

        named = sim_material(url)
    elif url.scheme == "qemu":
        from bench.transport.qemu import qemu_material

        named = qemu_material(url)
    elif url.scheme == "replay":
        from bench.transport.replay import recorded_material

        try:
            named = recorded_material(url)
        except TransportError:
            named = None  # a malformed replay URL: DevicePlant.open says so in its own line
    if named and named != material:
        raise click.ClickException(f"--device {device} is a {named} fin but --material is {material} (the selector "
                                   f"would fly {material} models on it); give --material {named} with models of that "
                                   "fin, or a device of that material")


#: what `closed-loop` writes into OUT (a second run into the same OUT is refused)
RUN_FILES = ("cycles.csv", "summary.json", "trajectory.png", "losses.png", "device_cycles.csv", "device.mcap")


@click.command("closed-loop")
@click.option("--plant", "plant_models", default=None, help=f"forward models as the plant: {_MODELS_HELP}")
@click.option("--device", default=None, help="device URL (sim://MATERIAL, a replay or a serial port)")
@click.option("--models", default="analytic", show_default=True, help=f"the selector's models: {_MODELS_HELP}")
@click.option("--mission", default="speed:0.25", show_default=True,
              help="'speed:V' or 'position:T:X,T:X,...' (piecewise linear)")
@click.option("--cycles", type=click.IntRange(min=1), default=200, show_default=True)
@click.option("--weights", default="0.8,0,0.2", show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="closed_loop_out", show_default=True)
@click.option("--record/--no-record", default=True, show_default=True,
              help="with --device: record the link into OUT/device.mcap (replay it with --device replay://...)")
@_common
def closed_loop(plant_models: str | None, device: str | None, models: str, mission: str, cycles: int, weights: str,
                seed: int, out_dir: str, record: bool, material: str, family: str, algorithm: str,
                steps: str, risk: float, max_spread: float | None, max_power: float | None, threads: int) -> None:
    """Fly a mission: controller -> inverse -> plant (a forward model or a device) -> vehicle, per flap cycle.

    With --device the run is hardware in the loop and, unless --no-record, the device link is recorded into
    OUT/device.mcap (finbench view/status/replay read it).
    """
    from analysis.closed_loop.controller import Mission
    from analysis.closed_loop.loop import ModelPlant, run_closed_loop, summary
    from analysis.closed_loop.plots import plot_run
    from analysis.inverse.risk import NoFeasibleGait

    _refuse_data_directory(out_dir, "closed-loop")
    held = [name for name in RUN_FILES if (Path(out_dir) / name).exists()]
    if held:
        raise click.ClickException(f"{out_dir} already holds a closed-loop run ({', '.join(held)}); give another "
                                   "--out or move that one away (nothing was overwritten)")

    if (plant_models is None) == (device is None):
        raise click.UsageError("give exactly one of --plant MODELS or --device URL")
    if device is not None:
        _check_device_material(device, material)
    m = _parse(Mission, mission)
    w = _parse(Weights, weights)
    _, sel, note = _selector(models, material, family, algorithm, _parse(StepSizes, steps),  # type: ignore[arg-type]
                       risk=_risk(risk, max_spread, max_power), threads=threads)
    from analysis.closed_loop.controller import ControllerGains
    from analysis.inverse.forward import reachable_thrust
    from bench.device import DeviceError
    from bench.transport import TransportError

    # before the device opens: an LSTM predicts this table for seconds on a loaded machine, and a device that
    # hears nothing for its watchdog period stops (the heartbeats go with the loop's reads)
    lo, hi = reachable_thrust(sel.model)
    if device is not None:
        from analysis.closed_loop.device_plant import DevicePlant

        try:
            plant = DevicePlant.open(device)
        except (DeviceError, TransportError, OSError) as exc:
            raise click.ClickException(f"--device {device}: {exc}") from None
    else:
        plant_model, _, _ = _selector(plant_models, material, family, algorithm, DEFAULT_STEPS,  # type: ignore
                                   threads=threads)
        plant = ModelPlant(plant_model, seed=seed)
    from tqdm import tqdm

    gains = ControllerGains(max_thrust_n=hi, min_thrust_n=lo)
    click.echo(f"requests limited to the selector's reachable thrust {lo:+.3f} .. {hi:+.3f} N")
    if 1 not in sel.directions:
        click.echo(f"the models know forward gaits only: requests below {lo:+.3f} N (braking) are limited to it; "
                   "record backward twins to brake by flapping backwards (docs/campaign.md)")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    recorder = None
    if device is not None and record:
        from analysis.closed_loop.recording import LoopRecorder

        spec = {"mission": mission, "cycles": cycles, "weights": weights, "seed": seed, "models": models,
                "material": material, "family": family, "algorithm": algorithm, "steps": steps, "risk": risk,
                "max_spread": max_spread, "max_power": max_power}
        recorder = LoopRecorder(out, plant, device, spec)  # type: ignore[arg-type]

    def on_cycle(r: object) -> None:
        if recorder is not None:
            recorder.cycle(r)  # type: ignore[arg-type]
        bar.update()

    try:
        with tqdm(total=cycles, unit="cycle", desc="closed loop") as bar:
            records = run_closed_loop(m, sel, plant, w, cycles,  # type: ignore[arg-type]
                                      gains=gains, seed=seed, on_cycle=on_cycle)
    except (DeviceError, TransportError) as exc:
        kept = f"; what it recorded is in {recorder.recorder.final}" if recorder is not None else ""
        raise click.ClickException(f"--device {device}: {exc}{kept}") from None
    except NoFeasibleGait as exc:
        raise click.ClickException(f"{exc} ({note[len('note: '):]})" if note else str(exc)) from None
    finally:
        if device is not None:
            plant.close()  # type: ignore[union-attr]
        if recorder is not None:
            recorder.finish()
    if device is not None:  # the device side of each cycle: device cycle index, samples, hold cycles, SIM_TRUTH
        rows = [c.as_dict() for c in plant.cycles]  # type: ignore[union-attr]
        with (out / "device_cycles.csv").open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
    with (out / "cycles.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(records[0].as_dict()))
        writer.writeheader()
        writer.writerows(r.as_dict() for r in records)
    s = summary(records, m)  # type: ignore[arg-type]
    (out / "summary.json").write_text(json.dumps(s, indent=1))
    plot_run(records, m, out)  # type: ignore[arg-type]
    for k, v in s.items():
        click.echo(f"{k:32s} {v:.4f}")
    extra = (", device_cycles.csv" if device is not None else "") + (", device.mcap" if recorder is not None else "")
    click.echo(f"wrote {out}/cycles.csv, summary.json, trajectory.png, losses.png{extra}")
    if note:
        click.echo(note, err=True)


@click.command()
@click.argument("models")
@click.option("--out", "out_dir", type=click.Path(file_okay=False), required=True,
              help="results directory (results.jsonl is appended to; rerun to resume)")
@click.option("--jobs", type=click.IntRange(min=0), default=0, help="worker processes (0: all cores)")
@click.option("--materials", default="rigid,pdms-1-10,pdms-1-20", show_default=True)
@click.option("--sets", "request_sets", default="random,normal", show_default=True)
@click.option("--family", default="dnn", show_default=True)
@click.option("--algorithm", type=click.Choice(ALGORITHMS), default="gps", show_default=True)
@click.option("--seed", type=click.IntRange(min=0), default=2025, show_default=True)
@click.option("--chunk", type=click.IntRange(min=1), default=33, show_default=True,
              help="weight combinations per work unit")
@click.option("--limit", type=click.IntRange(min=1), default=None,
              help="stop after this many new chunks (a partial run)")
@click.option("--no-plots", is_flag=True)
@click.option("--risk", "risk", type=float, default=0.0, show_default=True, help="kappa (see `finbench inverse`)")
@click.option("--max-spread", type=float, default=None, help="exclude gaits whose thrust sigma exceeds this (N)")
@click.option("--max-power", type=float, default=None, help="power ceiling (W) on the 90 % upper bound")
def sweep(models: str, out_dir: str, jobs: int, materials: str, request_sets: str, family: str, algorithm: str,
          seed: int, chunk: int, limit: int | None, no_plots: bool, risk: float, max_spread: float | None,
          max_power: float | None) -> None:
    """The paper's weight sweep: 231 weights x 1000 requests x materials x request sets, resumable."""
    import os

    from analysis.sweep import SweepError, SweepSpec, check_models, headline, run_sweep

    _refuse_data_directory(out_dir, "sweep")
    spec = SweepSpec(models, family, tuple(materials.split(",")), tuple(request_sets.split(",")), algorithm,
                     seed=seed, chunk_weights=chunk, risk=_risk(risk, max_spread, max_power))
    t0 = time.perf_counter()
    try:
        notes = check_models(spec)
        rows = run_sweep(spec, out_dir, jobs or os.cpu_count() or 1, limit)
    except SweepError as exc:
        raise click.ClickException(str(exc)) from None
    for note in notes:
        click.echo(note, err=True)
    click.echo(f"{len(rows)} weight rows in {out_dir}/results.jsonl ({time.perf_counter() - t0:.1f} s this run)")
    for name, h in headline(rows).items():
        click.echo(f"{name:22s} (0.8,0,0.2) vs (1,0,0): thrust loss +{h['thrust_loss_added_n']:.3f} N, "
                   f"power {h['power_at_1_0_0_w']:.2f} -> {h['power_at_08_0_02_w']:.2f} W "
                   f"({h['power_saved_pct']:.0f} % saved)")
    if not no_plots and rows:
        from analysis.sweep_plots import plot_sweep

        for p in plot_sweep(rows, out_dir):
            click.echo(f"wrote {p}")
