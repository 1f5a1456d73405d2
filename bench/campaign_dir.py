"""Start or resume a campaign directory: checks, checklist, journal, adoption of orphans, then the runner."""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import __version__
from bench import calibration as cal
from bench import campaign as cp
from bench import journal as jn
from bench.device import DeviceError, DeviceLost
from bench.runner import UI, Context, Runner
from bench.session import DeviceFaulted
from bench.transport import DeviceUrl, Link, check_url
from bench.transport.base import TransportError
from domain.recording.reader import RecordingError, read_recording
from domain.recording.writer import final_name, sha256_of

CAMPAIGN_COPY = "campaign.toml"


class SetupError(RuntimeError):
    """A run cannot start (bad input or a mismatch); one line naming the problem and the fix."""


@dataclass
class Outcome:
    """How a run ended: finished, stopped (operator) or halted (fault, lost device); the line to print."""

    result: str
    message: str
    exit_code: int


def load_calibration(c: cp.Campaign, now: dt.datetime, ui: UI) -> cal.Calibration:
    calibration = cal.load(c.calibration_file) if c.calibration_file else cal.nominal()
    if calibration.is_nominal:
        ui.warn("no calibration file in the campaign: recording with the nominal ADC scaling")
    warning = cal.check_age(calibration, now, c.calibration_max_age_days, c.calibration_on_stale)
    if warning:
        ui.warn(warning)
    return calibration


def check_material(c: cp.Campaign, device: DeviceUrl) -> None:
    if device.scheme == "sim":
        from bench.transport.sim import sim_material

        material = sim_material(device)
        if material != c.material:
            raise SetupError(f"campaign material is {c.material} but the device {device} simulates {material}; "
                             "fix campaign.material or the device URL")
    elif device.scheme == "replay":
        from bench.transport.replay import recorded_material

        recorded = recorded_material(device)
        if recorded and recorded != c.material:
            raise SetupError(f"campaign material is {c.material} but {device} was recorded with {recorded}; "
                             "fix campaign.material or the device URL")


def checklist(c: cp.Campaign, yes: bool, confirm: Callable[[str], bool]) -> None:
    """Ask each pre-run checklist item once (skipped with --yes)."""
    if yes:
        return
    for item in c.checklist:
        if not confirm(item.format(fin_id=c.fin_id, material=c.material, operator=c.operator)):
            raise SetupError(f"checklist item not confirmed: {item.format(fin_id=c.fin_id)!r}; fix it and run again")


def start(campaign_path: Path, out_dir: Path, device: str | None, yes: bool, ui: UI,
          open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
          observers: list[Any] | None = None) -> Outcome:
    """`finbench run`: a new campaign in OUT_DIR."""
    c = cp.load(campaign_path, device)
    if (out_dir / jn.JOURNAL_NAME).exists():
        raise SetupError(f"{out_dir} already holds a campaign; `finbench resume {out_dir}` continues it, or "
                         "choose a new --out directory")
    url = DeviceUrl.parse(c.device)  # the one parse of the device URL; the value is handed along from here
    check_material(c, url)
    check_url(url)  # a recording or a port that is not there: refused before OUT_DIR is made
    calibration = load_calibration(c, now, ui)
    checklist(c, yes, confirm)
    steps = cp.plan(c)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_atomic(out_dir / CAMPAIGN_COPY, c.source_text.encode())
    header = {"campaign_id": c.campaign_id, "campaign_sha256": c.source_sha256, "campaign_file": str(campaign_path),
              "device": c.device, "material": c.material, "fin_id": c.fin_id, "total": len(steps),
              "calibration": calibration.source, "software_version": __version__, "created": now.isoformat()}
    entries = [jn.GaitEntry(s.index, s.gait_id, "skipped" if s.action == "skip" else "pending",
                            reason="outside the attainable region (policy skip)" if s.action == "skip" else "")
               for s in steps]
    journal = jn.Journal.create(out_dir, header, entries)
    return _run(c, url, steps, out_dir, journal, calibration, ui, open_link, observers or [], clear_fault=False)


def resume(out_dir: Path, campaign_path: Path | None, device: str | None, yes: bool, ui: UI,
           open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
           clear_fault: bool = False, observers: list[Any] | None = None) -> Outcome:
    """`finbench resume`: exactly the gaits not done, after checking campaign, device and material."""
    state = jn.read(out_dir)
    h = state.header
    copy = out_dir / CAMPAIGN_COPY
    c = cp.load(campaign_path or copy)
    if c.source_sha256 != h["campaign_sha256"]:
        raise SetupError(f"{campaign_path or copy} differs from the campaign file this campaign started with "
                         f"(sha256 {h['campaign_sha256'][:12]}); resume with the original file")
    url = DeviceUrl.parse(h["device"])
    if device is not None and DeviceUrl.parse(device) != url:  # scheme, target and options, in any order
        raise SetupError(f"device {device} differs from the journal's {h['device']}; resume with --device "
                         f"{h['device']} (or start a new campaign)")
    c = cp.parse(c.source_text, str(copy), h["device"])
    if c.material != h["material"]:
        raise SetupError(f"campaign material {c.material} differs from the journal's {h['material']}")
    check_material(c, url)
    steps = cp.plan(c)
    if [s.gait_id for s in steps] != [e.gait_id for e in sorted(state.gaits.values(), key=lambda e: e.index)]:
        raise SetupError(f"{out_dir}: the planned gaits no longer match the journal; was the software changed?")
    journal = jn.Journal(out_dir)
    _verify_and_adopt(out_dir, state, journal, ui)
    calibration = load_calibration(c, now, ui)
    checklist(c, yes, confirm)
    remaining = {e.gait_id for e in state.remaining()}
    journal.session("resume", remaining=len(remaining), time=now.isoformat())
    todo = [s for s in steps if s.gait_id in remaining]
    return _run(c, url, todo, out_dir, journal, calibration, ui, open_link, observers or [], clear_fault, state)


def _verify_and_adopt(out_dir: Path, state: jn.JournalState, journal: jn.Journal, ui: UI) -> None:
    """Done files must be intact; a complete file the journal missed (killed after rename) is adopted."""
    for entry in state.gaits.values():
        path = out_dir / final_name(entry.gait_id)
        if entry.state == "done":
            if not path.exists():
                raise SetupError(f"{path}: the journal says done but the file is missing; restore it from a "
                                 "backup (or mark the gait pending by hand) before resuming")
            if sha256_of(path) != entry.sha256:
                raise SetupError(f"{path}: checksum differs from the journal; the finished file was altered")
        elif path.exists():
            try:
                read_recording(path, validate=True)
            except RecordingError:
                path.rename(path.with_suffix(".mcap.unreadable"))
                ui.warn(f"{path.name}: unreadable leftover set aside; the gait is re-run")
                continue
            entry.state, entry.file, entry.sha256 = "done", path.name, sha256_of(path)
            entry.reason = "adopted on resume: finished before the journal was updated"
            journal.update(entry)
    for partial in out_dir.glob(".*.mcap.partial"):
        partial.unlink()  # an interrupted attempt; its gait is not done and is re-run


def _run(c: cp.Campaign, url: DeviceUrl, steps: list[cp.GaitStep], out_dir: Path, journal: jn.Journal,
         calibration: cal.Calibration, ui: UI, open_link: Callable[[DeviceUrl], Link], observers: list[Any],
         clear_fault: bool, state: jn.JournalState | None = None) -> Outcome:
    state = state or jn.read(out_dir)
    ctx = Context(c, out_dir, url, calibration, open_link, ui, observers, clear_fault=clear_fault)
    runner = Runner(ctx, journal, state)
    done = len(state.gaits) - len(steps)
    ui.start(len(state.gaits), done)
    try:
        try:
            runner.connect()  # with clear_fault: a latched device is cleared (bench.session)
        except DeviceLost:
            runner.reconnect()
        info = runner.device.info if runner.device else None
        journal.session("start", device=url.text, device_id=info.device_id if info else "",
                        firmware_build_id=info.firmware_build_id if info else "", todo=len(steps))
        result = runner.run(steps)
    except DeviceFaulted as exc:
        runner.stop_actuators()
        return _halt(journal, out_dir, f"campaign stopped: {exc}", 2)
    except (DeviceError, TransportError, OSError) as exc:  # lost for good, refused, wrong version, replay refusal
        journal.session("halted", reason=str(exc))
        return _halt(journal, out_dir, f"campaign halted: {exc}", 2)
    finally:
        runner.stop_actuators()
        runner.disconnect()
        ui.close()
    final = jn.read(out_dir)
    counts = {k: len(v) for k, v in final.by_state().items() if v}
    summary = ", ".join(f"{n} {k}" for k, n in counts.items())
    journal.close()
    if result == "stopped":
        return Outcome("stopped", f"stopped by the operator: {summary}; `finbench resume {out_dir}` continues", 3)
    if final.complete:
        return Outcome("finished", f"campaign complete: {summary}", 0)
    return Outcome("finished", f"campaign ran to the end with gaits not done: {summary}; `finbench resume "
                               f"{out_dir}` re-runs them", 1)


def _halt(journal: jn.Journal, out_dir: Path, line: str, code: int) -> Outcome:
    journal.close()
    return Outcome("halted", f"{line}; the journal is consistent: `finbench resume {out_dir}` continues", code)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
