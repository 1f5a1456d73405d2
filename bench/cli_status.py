"""`finbench status DIR`: a summary table of a campaign directory's journal."""

from __future__ import annotations

from pathlib import Path

import click

from bench import journal as jn


@click.command()
@click.argument("directory", type=click.Path(file_okay=False, exists=True, path_type=Path))
@click.option("--all", "show_all", is_flag=True, help="List every gait, not only those not done.")
def status(directory: Path, show_all: bool) -> None:
    """Summarise the campaign in DIRECTORY: counts per state, then the gaits that are not done."""
    try:
        state = jn.read(directory)
    except jn.JournalError as exc:
        raise click.ClickException(str(exc)) from None
    h = state.header
    groups = state.by_state()
    click.echo(f"campaign {h.get('campaign_id')}  material {h.get('material')}  fin {h.get('fin_id')}  "
               f"device {h.get('device')}")
    click.echo("  ".join(f"{k}: {len(v)}" for k, v in groups.items()) + f"  total: {len(state.gaits)}")
    if state.sessions:
        last = state.sessions[-1]
        click.echo(f"last session event: {last.get('event')} {last.get('reason', '')}".rstrip())
    if state.torn_lines:
        click.echo("note: the last journal line was torn (process killed while writing); it is ignored")
    rows = sorted(state.gaits.values(), key=lambda e: e.index)
    rows = rows if show_all else [e for e in rows if e.state not in jn.FINAL_STATES]
    if rows:
        click.echo(f"{'gait':40} {'state':8} {'tries':>5}  reason / file")
        for e in rows:
            click.echo(f"{e.gait_id:40} {e.state:8} {e.attempts:>5}  {e.reason or e.file}")
    if state.complete:
        click.echo("all gaits done")
