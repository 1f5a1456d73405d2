"""`finbench status DIR | FILE.mcap`: a campaign directory's journal in a table, or what one recording holds."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from bench import journal as jn

LIST_LIMIT = 20  #: gaits listed without --all (a fresh 864-gait campaign would print 864 pending lines)


@click.command()
@click.argument("directory", type=click.Path(exists=True, path_type=Path))
@click.option("--all", "show_all", is_flag=True, help="List every gait, not only the first not done.")
@click.option("--junit", "junit", type=click.Path(dir_okay=False, path_type=Path),
              help="Also write JUnit XML for CI: one testsuite per campaign (DIRECTORY, or every campaign below it).")
def status(directory: Path, show_all: bool, junit: Path | None) -> None:
    """Summarise the campaign in DIRECTORY: counts per state, the device it runs on, why it last stopped, then the
    first gaits that are not done (--all: every gait).

    Given one .mcap recording instead (a gait, or a closed loop's device.mcap): what it was made with and holds.
    """
    if directory.is_file():
        if junit is not None:
            raise click.ClickException(f"--junit needs a campaign directory, not the file {directory}")
        _recording(directory)
        return
    if junit is not None and _write_junit(directory, junit):
        return
    try:
        state = jn.read(directory)
    except jn.JournalError as exc:
        raise click.ClickException(str(exc)) from None
    from bench.campaign_dir import current_device, journal_identity
    from bench.estimate import duration

    h = state.header
    groups = state.by_state()
    identity = journal_identity(state)
    who = f" ({identity[0]}, firmware {identity[1]})" if identity else ""
    click.echo(f"campaign {h.get('campaign_id')}  material {h.get('material')}  fin {h.get('fin_id')}  "
               f"device {current_device(state)}{who}")
    click.echo("  ".join(f"{k}: {len(v)}" for k, v in groups.items()) + f"  total: {len(state.gaits)}")
    if h.get("strategy"):  # an adaptive campaign: measured / budget, estimated model error, ETA (bench.planner)
        from bench.planner import status_lines

        for line in status_lines(state, directory):
            click.echo(line)
    calibration = h.get("calibration", "nominal")
    if h.get("calibration_copy"):
        calibration += f" (copy: {h['calibration_copy']}, sha256 {str(h.get('calibration_sha256'))[:12]})"
    click.echo(f"calibration: {calibration}" + (f"; override: {h['calibration_override']}"
                                                if h.get("calibration_override") else ""))
    for s in state.sessions:
        if s.get("event") == "device":
            click.echo(f"device changed: {s.get('previous')} -> {s.get('device')} ({s.get('reason')})")
    if state.sessions:
        last = state.sessions[-1]
        if last.get("event") == "halted" and last.get("guard"):
            click.echo(f"halted by the stop guard ({last['guard']}): {last.get('reason', '')}; "
                       f"{duration(float(last.get('wasted_s', 0)))} of tank time in {last.get('attempts', '?')} "
                       f"attempts produced nothing kept; `finbench resume {directory}` continues")
        elif last.get("event") == "halted":
            click.echo(f"halted: {last.get('reason', '')}; `finbench resume {directory}` continues")
        else:
            click.echo(f"last session event: {last.get('event')} {last.get('reason', '')}".rstrip())
    if state.torn_lines:
        click.echo("note: the last journal line was torn (process killed while writing); it is ignored")
    rows = sorted(state.gaits.values(), key=lambda e: e.index)
    rows = rows if show_all else [e for e in rows if e.state not in jn.FINAL_STATES]
    more = 0 if show_all else max(0, len(rows) - LIST_LIMIT)
    rows = rows if show_all else rows[:LIST_LIMIT]
    if rows:
        click.echo(f"{'gait':40} {'state':8} {'tries':>5}  reason / file")
        for e in rows:
            click.echo(f"{e.gait_id:40} {e.state:8} {e.attempts:>5}  {e.reason or e.file}")
    if more:
        click.echo(f"... and {more} more not done (`finbench status {directory} --all` lists every gait)")
    from bench.integrity import campaign_problems

    problems = campaign_problems(directory)  # done files against the journal's sha256
    for line in problems:
        click.echo(f"changed: {line}", err=True)
    settled = all(e.state in ("done", "failed", "skipped") for e in state.gaits.values())
    if h.get("strategy") and settled and not problems:  # failed gaits of a plan are replaced, not re-run
        from bench.planner import finished

        if not finished(state):  # every chosen gait done, but the planner has not ended the campaign
            click.echo(f"campaign not finished: the planner has measured {len(groups.get('done', []))} of "
                       f"{h.get('budget_gaits')} budgeted gaits; `finbench resume {directory}` continues")
        else:
            click.echo("campaign complete (the planner's stop rule is above)")
    elif state.complete and not problems:
        click.echo("all gaits done" + (f" ({len(groups['skipped'])} skipped by the attainable-region policy)"
                                       if groups["skipped"] else ""))
    if problems:
        raise click.ClickException(f"{len(problems)} done recording(s) differ from the journal (listed above); "
                                   "restore them from a backup, or `finbench verify` to check again")


def _write_junit(directory: Path, path: Path) -> bool:
    """JUnit XML of DIRECTORY's campaign(s) (bench.junit); True when DIRECTORY is a folder of campaigns (then there
    is no one campaign to summarise)."""
    from bench import junit
    from bench.outputs import OutputError, check_output

    try:
        check_output(path, "junit", "--junit")
    except OutputError as exc:
        raise click.ClickException(str(exc)) from None
    campaigns = junit.find_campaigns(directory)
    if not campaigns:
        raise click.ClickException(f"{directory}: no campaign (journal.jsonl) in it or below it; give a campaign "
                                   "directory made by `finbench run`")
    try:
        xml = junit.write(path, campaigns, junit.analysis_qa_flags())
    except junit.JUnitError as exc:
        raise click.ClickException(str(exc)) from None
    click.echo(f"JUnit XML: {path} ({len(campaigns)} campaign(s), {xml.tests} gaits, {xml.failures} failed, "
               f"{xml.skipped} skipped)", err=True)
    if campaigns == [directory]:
        return False  # the summary below checks the files and exits 1 on a changed one
    from bench.integrity import campaign_problems

    damaged = []
    for c in campaigns:
        try:
            problems = campaign_problems(c)
        except jn.JournalError as exc:
            problems = [str(exc)]
        for line in problems:
            click.echo(f"changed: {line}", err=True)
        if problems:
            damaged.append(str(c))
    if damaged:
        raise click.ClickException(f"{len(damaged)} of {len(campaigns)} campaign(s) have done recordings that differ "
                                   f"from their journal ({', '.join(damaged)}; listed above); restore them from a "
                                   "backup, or `finbench verify` to check again")
    return True


def _recording(path: Path) -> None:
    """One recording: its kind, device, settings (the campaign gait or the closed loop's), samples and channels."""
    import json

    from bench.integrity import check_recording
    from domain.recording.merge import is_merged, read_merged
    from domain.recording.reader import RecordingError, read_recording

    if is_merged(path):  # `finbench merge`'s file: one line per gait, not one gait with every gait's samples
        try:
            recs = read_merged(path)
        except RecordingError as exc:
            raise click.ClickException(str(exc)) from None
        click.echo(f"{path}: merged campaign file (`finbench merge`) with {len(recs)} gaits")
        for r in recs:
            click.echo(f"  {r.metadata.get('gait_id', '?')}: {len(r.index)} samples ({_seconds(r):.1f} s of "
                       "device time)")
        return
    try:
        check_recording(path)
        rec = read_recording(path)
    except RecordingError as exc:
        raise click.ClickException(str(exc)) from None
    meta = rec.metadata
    kind = meta.get("kind", "campaign gait")
    click.echo(f"{path}: {kind} recording {meta.get('gait_id', '')}, device {meta.get('device_url', '?')} "
               f"({meta.get('firmware_build_id', '?')}), software {meta.get('software_version', '?')}, "
               f"started {meta.get('start_time', '?')}")
    if kind == "closed-loop":
        spec = json.loads(meta.get("closed_loop", "{}"))
        click.echo("closed loop: " + "  ".join(f"--{k} {v}" for k, v in spec.items()))
    elif rec.gait:
        g = rec.gait
        click.echo(f"gait: {g.get('frequency_hz')} Hz, stroke {g.get('stroke_amplitude_deg')} deg, pitch "
                   f"{g.get('pitch_amplitude_deg')} deg, offset {g.get('stroke_pitch_offset_deg')} deg, "
                   f"{g.get('direction', 'forward')}")
    seconds = _seconds(rec)
    click.echo(f"samples: {len(rec.index)} ({seconds:.1f} s of device time); channels: "
               + ", ".join(f"{k} {v}" for k, v in sorted(rec.message_counts.items()) if v))


def _seconds(rec: Any) -> float:
    """Device time a recording spans: its samples' t_us span plus one sample period (the rate can change within
    a session's first gait, before CONFIGURE takes effect, so count / rate would be wrong)."""
    t_us = rec.t_us
    if len(t_us) == 0:
        return 0.0
    step = float(t_us[-1] - t_us[-2]) if len(t_us) > 1 else 0.0
    return (float(t_us[-1] - t_us[0]) + step) / 1e6
