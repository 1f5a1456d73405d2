"""`finbench run` and `finbench resume`: thin click wrappers around bench.campaign_dir."""

from __future__ import annotations

import datetime as dt
import logging
import sys
from pathlib import Path
from typing import Any

import click

from bench import campaign_dir
from bench.calibration import CalibrationError
from bench.campaign import CampaignError
from bench.journal import JournalError
from bench.logs import styled
from bench.progress import TerminalUI


def _common(fn: Any) -> Any:
    fn = click.option("--yes", "-y", is_flag=True, help="Answer the pre-run checklist (unattended runs, CI).")(fn)
    fn = click.option("--view", is_flag=True, help="Stream the run to Rerun (viewer, or .rrd without a display).")(fn)
    fn = click.option("--junit", "junit", type=click.Path(dir_okay=False, path_type=Path),
                      help="Also write the campaign's result as JUnit XML for CI (one testcase per gait).")(fn)
    return fn


def _live_view(out: Path, samples: int) -> Any:
    """The --view observer, made once the campaign is known (it says where an .rrd goes and its expected size)."""
    from bench.live_view import LiveView

    return LiveView.for_run(out, expected_samples=samples)


def _execute(action: Any, view: bool, out: Path, junit: Path | None = None, **kwargs: Any) -> None:
    from bench.transport import TransportError, open_link

    if junit is not None:  # checked before the device is connected: a bad path must not cost a campaign
        from bench.outputs import OutputError, check_output

        try:
            check_output(junit, "junit", "--junit", campaign=out)
        except OutputError as exc:
            raise click.ClickException(str(exc)) from None
    ui = TerminalUI()
    ui.install()
    observers: list[Any] = []
    try:
        outcome = action(ui=ui, open_link=open_link, confirm=lambda item: click.confirm(item, default=False),
                         now=dt.datetime.now(dt.UTC), observers=observers, interactive=sys.stdin.isatty(),
                         live_view=_live_view if view else None, **kwargs)
    except (CampaignError, JournalError, CalibrationError, campaign_dir.SetupError, TransportError) as exc:
        ui.close()
        raise click.ClickException(str(exc)) from None
    finally:
        for o in observers:
            close = getattr(o, "close", None)
            if close is not None:
                close()
    if junit is not None:
        _write_junit(junit, out)
    if outcome.exit_code == 0:
        click.echo(outcome.message)
    else:
        click.echo(styled(outcome.message, logging.ERROR if outcome.result == "halted" else logging.WARNING,
                          sys.stderr), err=True)
    sys.exit(outcome.exit_code)


def _write_junit(path: Path, out: Path) -> None:
    """The campaign's JUnit XML (bench.junit); a file that cannot be written is one line, the run's result stands."""
    from bench import junit

    try:
        junit.write(path, [out], junit.analysis_qa_flags())
    except junit.JUnitError as exc:
        click.echo(styled(f"Error: {exc}", logging.ERROR, sys.stderr), err=True)
        sys.exit(1)
    click.echo(f"JUnit XML: {path}", err=True)


@click.command()
@click.argument("campaign_file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--device", help="Device URL; overrides campaign.device (e.g. /dev/ttyACM0, sim://pdms-1-10).")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Campaign directory (one MCAP per gait + journal.jsonl).")
@click.option("--accept-calibration", is_flag=True,
              help="Use a calibration fitted on another board anyway (recorded in the journal and recordings).")
@_common
def run(campaign_file: Path, device: str | None, out: Path, accept_calibration: bool, yes: bool, view: bool,
        junit: Path | None) -> None:
    """Run CAMPAIGN_FILE against a device, recording every gait to OUT (its log: OUT/finbench.log)."""
    _execute(campaign_dir.start, view, out, junit, campaign_path=campaign_file, out_dir=out, device=device, yes=yes,
             accept_calibration=accept_calibration)


@click.command()
@click.argument("out", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--campaign", "campaign_file", type=click.Path(dir_okay=False, path_type=Path),
              help="The campaign file (checked against the journal; default: the copy in DIR).")
@click.option("--device", help="Device URL: another port or URL is accepted for the same device (its INFO identity; "
                                "noted in the journal); default: the one it last ran on.")
@click.option("--clear-fault", is_flag=True, help="Send CLEAR_FAULT after connecting (the cause is fixed).")
@_common
def resume(out: Path, campaign_file: Path | None, device: str | None, clear_fault: bool, yes: bool,
           view: bool, junit: Path | None) -> None:
    """Continue the campaign in OUT with exactly the gaits not done."""
    _execute(campaign_dir.resume, view, out, junit, out_dir=out, campaign_path=campaign_file, device=device, yes=yes,
             clear_fault=clear_fault)
