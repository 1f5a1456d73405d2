"""`finbench demo`, the main job: simulated campaigns -> dataset -> models -> closed loop -> report.

Each step is the very command a user would type (run as a child process, so its own progress bar shows), and the
demo prints which step it is on, the time so far and an ETA from the steps' typical share of the whole.
"""

from __future__ import annotations

import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import click

from domain.materials import MATERIALS

#: a subset of the paper's table with every gait's backward twin (so negative thrust requests can be met):
#: 5 x 4 x 3 x 2 x 2 = 240 gaits per fin, about 40 s each on the simulated bench at speed=max
DEMO_GRID = """\
[grid]
stroke_amplitude_deg = [0, 15, 25, 40, 55]
pitch_amplitude_deg = [0, 15, 32, 55]
frequency_hz = [0.75, 1.25, 2.0]
stroke_pitch_offset_deg = [-22.5, 22.5]
directions = ["forward", "backward"]
"""

CAMPAIGN = """\
# finbench demo campaign (written by `finbench demo`): a subset of the paper's table on the simulated bench.
[campaign]
id = "demo-{material}"
material = "{material}"
fin_id = "demo-fin"
operator = "finbench demo"
device = "sim://{material}?seed={seed}&speed=max"

[gait]
cycles = 10
settle_s = 0.2
rest_s = 0.5

{grid}
"""


@dataclass(frozen=True)
class Step:
    """One command of the demo, with its typical share of the total time (for the ETA)."""

    title: str
    args: list[str]
    weight: float


def plan(out: Path, seed: int, cycles: int) -> list[Step]:
    """The demo's commands, in order."""
    steps = []
    for m in MATERIALS:
        cfg = out / "campaigns" / f"{m}.toml"
        steps.append(Step(f"campaign on sim://{m}", ["run", str(cfg), "--out", str(out / "campaigns" / m), "--yes"],
                          1.0))
    dataset, models = out / "dataset", out / "models"
    steps += [
        Step("extract the dataset", ["extract", *(str(out / "campaigns" / m) for m in MATERIALS), "-o", str(dataset)],
             0.4),
        Step("dataset summary", ["dataset", "show", str(dataset)], 0.05),
        Step("train forward models", ["train", str(dataset), "--family", "linear,dnn", "-o", str(models),
                                      "--seed", str(seed), "--quiet"], 1.5),
        Step("evaluate the models", ["evaluate", str(models), str(dataset)], 0.3),
        Step("closed loop against sim://pdms-1-10", [
            "closed-loop", "--device", f"sim://pdms-1-10?seed={seed}&speed=max", "--models", str(models),
            "--material", "pdms-1-10", "--family", "dnn", "--cycles", str(cycles),
            "--out", str(out / "closed_loop")], 0.8),
        Step("the analyst's report", ["report", str(dataset), "--models", str(models), "-o", str(out / "report")],
             0.6),
    ]
    return steps


def write_campaigns(out: Path, seed: int) -> None:
    """The three demo campaign files."""
    (out / "campaigns").mkdir(parents=True)
    for m in MATERIALS:
        (out / "campaigns" / f"{m}.toml").write_text(CAMPAIGN.format(material=m, seed=seed, grid=DEMO_GRID))


def run_steps(steps: list[Step]) -> None:
    """Run each step, printing step i/N, elapsed time and ETA; stop at the first failure."""
    total = sum(s.weight for s in steps)
    done = 0.0
    t0 = time.monotonic()
    for i, step in enumerate(steps, 1):
        elapsed = time.monotonic() - t0
        eta = f", ETA {elapsed / done * (total - done):.0f} s" if done else ""
        click.secho(f"[{i}/{len(steps)}] {step.title}  (elapsed {elapsed:.0f} s{eta})", bold=True)
        click.echo("  $ finbench " + " ".join(step.args))
        proc = subprocess.run([sys.executable, "-m", "bench", *step.args])
        if proc.returncode != 0:
            raise click.ClickException(f"step {i} ({step.title}) failed with exit status {proc.returncode}")
        done += step.weight
    click.secho(f"demo complete in {time.monotonic() - t0:.0f} s", bold=True)


@click.command()
@click.option("--out", "out_root", default="demo-out", show_default=True, type=click.Path(path_type=Path),
              help="Parent folder; each demo writes a new time-stamped folder inside it.")
@click.option("--seed", type=click.IntRange(min=0, max=2**63 - 1), default=1, show_default=True,
              help="Seed of the simulated bench and of training.")
@click.option("--cycles", type=click.IntRange(min=1), default=100, show_default=True,
              help="Flap cycles of the closed-loop mission.")
def demo(out_root: Path, seed: int, cycles: int) -> None:
    """Run the whole chain on the simulated bench: campaigns, extraction, models, closed loop, report."""
    out = out_root / time.strftime("%Y%m%d-%H%M%S")
    if out.exists():
        raise click.ClickException(f"{out} already exists; wait a second and run again")
    write_campaigns(out, seed)
    click.echo(f"demo output: {out}")
    run_steps(plan(out, seed, cycles))
    click.echo(f"report: {out / 'report' / 'report.html'}")
