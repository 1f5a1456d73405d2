"""The `finbench` command: a click group whose subcommands load their modules only when run."""

from __future__ import annotations

import importlib
from typing import Any

import click

from bench import __version__

#: command name -> ("module:attribute" of its click command, one-line help). Modules load only when their
#: command runs, so `finbench --help` never imports torch or the recorder.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("bench.demo:demo", "The main job: simulated campaigns -> dataset -> models -> closed loop -> report."),
    "decode": ("bench.cli_decode:decode", "Decode a raw serial byte capture to JSON lines."),
    "sim": ("bench.cli_sim:sim", "Start the simulated bench on a pseudo-terminal and print its port."),
    "replay": ("bench.cli_replay:replay", "Serve a recording as a device on a pseudo-terminal."),
    "campaign": ("bench.cli_campaign:campaign", "Write or check a campaign file (campaign init / check)."),
    "run": ("bench.cli_run:run", "Run a campaign against a device URL, recording every gait to MCAP."),
    "resume": ("bench.cli_run:resume", "Continue an interrupted campaign with exactly the gaits not done."),
    "status": ("bench.cli_status:status", "Summarise a campaign directory's journal."),
    "view": ("bench.cli_view:view", "Show a recording in Rerun (or save an .rrd)."),
    "ports": ("bench.cli_ports:ports", "List serial ports, hinting at the likely fin controller."),
    "extract": ("analysis.cli_extract:extract", "Extract gait recordings into a Parquet dataset."),
    "dataset": ("analysis.cli_extract:dataset", "Inspect a dataset (dataset show)."),
    "inverse": ("analysis.cli_inverse:inverse", "Pick the next gait for a thrust request (inverse search)."),
    "closed-loop": ("analysis.cli_inverse:closed_loop", "Fly a mission with the inverse selector against a plant."),
    "sweep": ("analysis.cli_inverse:sweep", "The paper's weight sweep over random/normal requests (resumable)."),
    "can-export": ("bench.cli_can:can_export", "Export a recording's raw CAN frames to BLF or ASC."),
    "calibrate": ("bench.cli_calibrate:calibrate", "Walk through sensor calibration and write a calibration file."),
    "train": ("analysis.cli_models:train", "Train forward models (gait -> thrust, power) on a dataset."),
    "evaluate": ("analysis.cli_models:evaluate", "Tabulate forward-model errors (test split, holdout) and runtime."),
    "interpolate": ("analysis.cli_models:interpolate", "Predict the paper's dense gait grid to Parquet."),
    "report": ("analysis.cli_report:report", "Build the analyst's HTML report from a dataset (and models)."),
    "fault-proxy": ("bench.cli_fault_proxy:fault_proxy", "Forward bytes between two ports with seeded faults."),
}


class LazyGroup(click.Group):
    """A click group that imports each subcommand's module the first time it is needed."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, cmd_name: str) -> click.Command | None:
        entry = COMMANDS.get(cmd_name)
        if entry is None:
            return None
        module, attr = entry[0].split(":")
        command: Any = getattr(importlib.import_module(module), attr)
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1]) for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "-V", "--version", prog_name="finbench")
def main() -> None:
    """finbench: test-bench toolchain for flapping-fin underwater vehicles."""
