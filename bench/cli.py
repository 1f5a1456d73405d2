"""The `finbench` command: a click group whose subcommands load their modules only when run."""

from __future__ import annotations

import importlib
import logging
import sys
from pathlib import Path
from typing import Any

import click

from bench import __version__, logs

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
    "merge": ("bench.cli_merge:merge", "Merge a campaign's gait recordings into one MCAP file."),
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
    "verify": ("analysis.cli_verify:verify", "Check a campaign, dataset or models folder against its checksums."),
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

    def main(self, *args: Any, **kwargs: Any) -> Any:
        """click's main, with errors logged and coloured (red on a terminal, not with NO_COLOR). A closed stdout
        (`finbench decode X | head -1`) ends the command quietly, exit 1, as click does: commands let
        BrokenPipeError through."""
        standalone = kwargs.pop("standalone_mode", True)
        try:
            rv = super().main(*args, standalone_mode=False, **kwargs)
        except click.ClickException as exc:
            if not standalone:
                raise
            logs.get().error(exc.format_message(), extra=logs.SHOWN)
            if isinstance(exc, click.UsageError) or not logs.use_colour(sys.stderr):
                exc.show()
            else:
                click.echo(logs.styled(f"Error: {exc.format_message()}", logging.ERROR, sys.stderr), err=True)
            sys.exit(exc.exit_code)
        except click.Abort:
            if not standalone:
                raise
            click.echo("Aborted!", err=True)
            sys.exit(1)
        except OSError as exc:  # a path the user gave that cannot be made, read or written: one line, no traceback
            if not standalone or isinstance(exc, BrokenPipeError) or exc.filename is None:
                raise
            line = f"{exc.filename}: {exc.strerror or exc}; check the path and its permissions"
            logs.get().error(line, extra=logs.SHOWN)
            click.echo(logs.styled(f"Error: {line}", logging.ERROR, sys.stderr), err=True)
            sys.exit(1)
        if not standalone:
            return rv
        sys.exit(rv if isinstance(rv, int) else 0)  # click returns an Exit's code (--help, --version) here


def _logging(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
    """-v / --log-file: configure bench.logs once both are known (the last of the two callbacks does it)."""
    if param.name == "log_file" and value is not None and not logs.appendable_log(value):
        raise click.BadParameter(f"{value} exists and is not a log finbench wrote; give another --log-file or delete "
                                 "it first (nothing was written)")
    ctx.meta[param.name or ""] = value
    if "verbose" in ctx.meta and "log_file" in ctx.meta:
        logs.configure(ctx.meta["verbose"], ctx.meta["log_file"])
    return value


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, "-V", "--version", prog_name="finbench")
@click.option("-v", "--verbose", count=True, expose_value=False, is_eager=True, callback=_logging,
              help="More on the terminal: -v progress notes (INFO), -vv debugging detail.")
@click.option("--log-file", type=click.Path(dir_okay=False, path_type=Path), expose_value=False, is_eager=True,
              callback=_logging, help="Also append every log record (DEBUG and up) to this file.")
def main() -> None:
    """finbench: test-bench toolchain for flapping-fin underwater vehicles.

    `run` and `resume` keep a log in the campaign directory (DIR/finbench.log). Warnings and errors are coloured on
    a terminal; set NO_COLOR to turn that off."""
