"""Start or resume a campaign directory: checks, checklist, the device's identity, journal, adoption of orphans,
then the runner.

A campaign is bound to the device that ran it by identity, not by URL text (docs/campaign.md, "Device identity"):
the journal keeps the URL used and the device's INFO (device_id, firmware build) from each session's HELLO. A resume
may name another port or URL for the same device (a USB replug: /dev/ttyACM0 -> /dev/ttyACM1, a /dev/serial/by-id
path, options that change no data such as speed): it is accepted and noted in the journal (session event
`device`). Another identity, or another value of an option that changes the data (sim://'s seed), is refused with
the fix. Paths in a campaign file are relative to its folder; the calibration used is copied into the campaign
directory with its checksum, and resume uses that copy.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench import __version__, logs
from bench import calibration as cal
from bench import campaign as cp
from bench import journal as jn
from bench import lock as lk
from bench import planner as pn
from bench.device import DeviceError, DeviceLost
from bench.estimate import duration
from bench.runner import UI, CampaignHalted, Context, Runner
from bench.session import DeviceFaulted
from bench.transport import DeviceUrl, Link, check_url, device_key
from bench.transport.base import TransportError
from domain.recording.reader import RecordingError, read_recording
from domain.recording.writer import final_name, sha256_of
from protocol.messages import Info

CAMPAIGN_COPY = "campaign.toml"
CALIBRATION_COPY = "calibration.json"  #: the calibration the campaign started with, byte for byte
log = logs.get("campaign")


class SetupError(RuntimeError):
    """A run cannot start (bad input or a mismatch); one line naming the problem and the fix."""


@dataclass
class Outcome:
    """How a run ended: finished, stopped (operator) or halted (fault, lost device); the line to print."""

    result: str
    message: str
    exit_code: int


def load_calibration(c: cp.Campaign, now: dt.datetime, ui: UI) -> cal.Calibration:
    """The campaign's calibration file (relative to the campaign file's folder), checked for its age; nominal
    scaling when it names none."""
    path = c.calibration_path
    if path is None:
        ui.warn("no calibration file in the campaign: recording with the nominal ADC scaling")
        return cal.nominal()
    try:
        calibration = cal.load(path.resolve())
    except cal.CalibrationError as exc:
        where = (f" (calibration.file = {c.calibration_file!r} is relative to the campaign file's folder "
                 f"{Path(c.source_path).parent})" if not Path(c.calibration_file).expanduser().is_absolute() else "")
        raise cal.CalibrationError(f"{exc}{where}") from None
    warning = cal.check_age(calibration, now, c.calibration_max_age_days, c.calibration_on_stale)
    if warning:
        ui.warn(warning)
    return calibration


def board_mismatch(calibration: cal.Calibration, info: Info | None) -> str | None:
    """A line when the calibration was fitted on another board than the connected device (None when it matches,
    or when either side does not say: nominal scaling, a file without device_id)."""
    if info is None or calibration.is_nominal or not calibration.device_id:
        return None
    if calibration.device_id == info.device_id:
        return None
    return (f"calibration {calibration.source} was fitted on board {calibration.device_id}, but the device is "
            f"{info.device_id}")


def refuse_board(line: str) -> SetupError:
    """The refusal of a wrong-board calibration, with the fix."""
    return SetupError(f"{line}; calibrate this board (`finbench calibrate --device URL`) and point calibration.file "
                      "at the new file, or pass --accept-calibration to use it anyway (recorded in the journal)")


def check_material(c: cp.Campaign, device: DeviceUrl) -> None:
    if device.scheme == "sim":
        from bench.transport.sim import sim_material, sim_materials

        material = sim_material(device)
        if material not in sim_materials():  # sim:// and sim://nofin: name the URL's mistake, not a mismatch
            raise SetupError(f"unknown material '{material}' in {device} (valid: {', '.join(sim_materials())}); "
                             f"this campaign's fin is {c.material}: give --device sim://{c.material}")
        if material != c.material:
            raise SetupError(f"campaign material is {c.material} but the device {device} simulates {material}; "
                             "fix campaign.material or the device URL")
        block_ms = 1000 * c.block_samples / c.sample_rate_hz  # in lockstep the host heartbeats once per block
        if block_ms >= c.watchdog_ms:  # (bench.device; a real port's wall-clock keep-alive feeds a board's watchdog)
            raise SetupError(f"sampling.block_samples = {c.block_samples} at sampling.sample_rate_hz = "
                             f"{c.sample_rate_hz} is one block every {block_ms:g} ms, not shorter than "
                             f"sampling.watchdog_ms = {c.watchdog_ms}: {device} would stop with WATCHDOG_TRIP "
                             "(one heartbeat per block); lower block_samples, or raise sample_rate_hz or watchdog_ms")
    elif device.scheme == "replay":
        from bench.transport.replay import recorded_material

        recorded = recorded_material(device)
        if recorded and recorded != c.material:
            raise SetupError(f"campaign material is {c.material} but {device} was recorded with {recorded}; "
                             "fix campaign.material or the device URL")


def checklist(c: cp.Campaign, yes: bool, confirm: Callable[[str], bool], interactive: bool = True) -> None:
    """Ask each pre-run checklist item once (skipped with --yes). Without a terminal to ask on: add --yes."""
    if yes:
        return
    if not interactive:
        raise SetupError("the pre-run checklist needs a terminal to ask on (stdin is not one); check the items "
                         f"({'; '.join(_item(c, item) for item in c.checklist)}), then add --yes")
    for item in c.checklist:
        if not confirm(_item(c, item)):
            raise SetupError(f"checklist item not confirmed: {_item(c, item)!r}; fix it and run again")


def _item(c: cp.Campaign, item: str) -> str:
    """A checklist item with its placeholders filled (the campaign file's check refused any others)."""
    return item.format(fin_id=c.fin_id, material=c.material, operator=c.operator)


def start(campaign_path: Path, out_dir: Path, device: str | None, yes: bool, ui: UI,
          open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
          observers: list[Any] | None = None, accept_calibration: bool = False, interactive: bool = True,
          live_view: Callable[[Path, int], Any] | None = None) -> Outcome:
    """`finbench run`: a new campaign in OUT_DIR. The device is connected before anything is written, so a
    calibration fitted on another board is refused with nothing made (unless `accept_calibration`). OUT_DIR is
    locked (bench.lock) for the whole run; a run refused before it wrote anything leaves no directory behind."""
    made = [d for d in (out_dir, *out_dir.parents) if not d.exists()]  # deepest first: removed again if left empty
    lock = _lock(out_dir, "run")
    try:
        with logs.CampaignLog() as clog:  # the warnings from here on go to OUT_DIR/finbench.log once it exists
            return _start(campaign_path, out_dir, device, yes, ui, open_link, confirm, now, observers,
                          accept_calibration, interactive, live_view, clog)
    finally:
        lock.release(remove_empty_dir=bool(made))
        for d in made[1:]:
            try:
                d.rmdir()
            except OSError:
                break  # not empty (or gone): its parents stay too


def _lock(out_dir: Path, command: str) -> lk.CampaignLock:
    """The campaign directory's lock (one writer at a time), or SetupError naming its holder."""
    try:
        lock = lk.CampaignLock(out_dir, command).acquire()
    except lk.LockError as exc:
        raise SetupError(str(exc)) from None
    if lock.recovered:
        log.info("%s: took over the lock of PID %s (no longer running)", out_dir, lock.recovered.get("pid"))
    return lock


def _start(campaign_path: Path, out_dir: Path, device: str | None, yes: bool, ui: UI,
           open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
           observers: list[Any] | None, accept_calibration: bool, interactive: bool,
           live_view: Callable[[Path, int], Any] | None, clog: logs.CampaignLog) -> Outcome:
    c = cp.load(campaign_path, device)
    if (out_dir / jn.JOURNAL_NAME).exists():
        raise SetupError(f"{out_dir} already holds a campaign; `finbench resume {out_dir}` continues it, or "
                         "choose a new --out directory")
    others = sorted(p.name for p in out_dir.iterdir() if p.name != lk.LOCK_NAME)
    if others:  # an output directory must be empty or a campaign's (resume): never mix a campaign into others
        raise SetupError(f"{out_dir}: not empty and not a campaign directory (holds {', '.join(others[:3])}"
                         f"{', ...' if len(others) > 3 else ''}); choose a new or empty --out directory")
    url = DeviceUrl.parse(c.device)  # the one parse of the device URL; the value is handed along from here
    check_material(c, url)
    check_url(url)  # a recording or a port that is not there: refused before OUT_DIR is made
    calibration = load_calibration(c, now, ui)
    checklist(c, yes, confirm, interactive)
    steps = cp.plan(c)
    pn.check_plan(c, steps, url)  # a plan that can measure nothing: refused before the device is touched
    observers = observers if observers is not None else []  # the caller's list: it closes what is added (--view)
    runner = Runner(Context(c, out_dir, url, calibration, open_link, ui, observers), None, None)  # type: ignore
    failure = _connect(runner)
    if failure is not None and not isinstance(failure, DeviceFaulted):  # the device never answered: make nothing
        runner.disconnect()
        raise SetupError(f"{failure}; nothing was written to {out_dir}: fix the device or its URL and run again")
    try:
        return _start_connected(c, campaign_path, out_dir, url, calibration, steps, runner, failure, ui,
                                accept_calibration, live_view, now, clog)
    except BaseException:
        runner.disconnect()  # _run disconnects once it runs; a refusal or an error before it does it here
        raise


def _start_connected(c: cp.Campaign, campaign_path: Path, out_dir: Path, url: DeviceUrl,
                     calibration: cal.Calibration, steps: list[cp.GaitStep], runner: Runner,
                     failure: BaseException | None, ui: UI, accept_calibration: bool,
                     live_view: Callable[[Path, int], Any] | None, now: dt.datetime,
                     clog: logs.CampaignLog) -> Outcome:
    """start(), once the device answered (or did not: `failure`): the board check, then the directory and journal."""
    observers = runner.ctx.observers
    info = runner.device.info if runner.device is not None else None
    override = ""
    mismatch = board_mismatch(calibration, info)
    if mismatch:
        if not accept_calibration:
            raise refuse_board(mismatch)
        override = f"{mismatch}: used anyway (--accept-calibration)"
        ui.warn(override)
    out_dir.mkdir(parents=True, exist_ok=True)
    _write_atomic(out_dir / CAMPAIGN_COPY, c.source_text.encode())
    header: dict[str, Any] = {
        "campaign_id": c.campaign_id, "campaign_sha256": c.source_sha256,
        "campaign_file": str(Path(campaign_path).resolve()), "device": c.device,
        "device_id": info.device_id if info else "", "firmware_build_id": info.firmware_build_id if info else "",
        "material": c.material, "fin_id": c.fin_id, "total": len(steps), "calibration": calibration.source,
        "software_version": __version__, "created": now.isoformat()}
    if not calibration.is_nominal:
        _write_atomic(out_dir / CALIBRATION_COPY, Path(calibration.source).read_bytes())
        header.update(calibration_copy=CALIBRATION_COPY, calibration_sha256=sha256_of(out_dir / CALIBRATION_COPY),
                      calibration_device_id=calibration.device_id, calibration_created=calibration.created)
    if override:
        header["calibration_override"] = override
    if pn.adaptive(c):  # the planner adds each gait's entry when it chooses the gait (bench.planner)
        header.update(strategy=c.plan_strategy, candidates=len(pn.candidates(steps)),
                      budget_gaits=pn.budget_gaits(c, len(pn.candidates(steps))))
        header["total"] = header["budget_gaits"]
        steps = []
    entries = [jn.GaitEntry(s.index, s.gait_id, "skipped" if s.action == "skip" else "pending",
                            reason="outside the attainable region (policy skip)" if s.action == "skip" else "")
               for s in steps]
    journal = jn.Journal.create(out_dir, header, entries)
    runner.journal, runner.state = journal, jn.read(out_dir)
    runner.calibration_override = override
    todo: Any = [s for s in steps if s.action != "skip"]  # policy skip: journaled skipped, never run
    clog.open(out_dir)
    log.info("run %s into %s on %s (%s, firmware %s): %d gaits, %d skipped", campaign_path, out_dir, url,
             header["device_id"] or "not connected", header["firmware_build_id"] or "?", len(todo),
             len(steps) - len(todo))
    if pn.adaptive(c):
        log.info("%s plan: up to %d of %d candidate gaits", c.plan_strategy, header["budget_gaits"],
                 header["candidates"])
        todo = _planned(runner, c, out_dir)
    _add_view(live_view, observers, out_dir, c, todo, url, ui)
    return _run(runner, todo, failure, journal, out_dir, url)


def current_device(state: jn.JournalState) -> str:
    """The device URL the campaign last ran on: the latest session start's, else the header's."""
    for s in reversed(state.sessions):
        if s.get("event") == "start" and s.get("device"):
            return str(s["device"])
    return str(state.header["device"])


def journal_identity(state: jn.JournalState) -> tuple[str, str] | None:
    """(device_id, firmware_build_id) the campaign last ran on (INFO at HELLO), or None if it never connected."""
    for s in reversed(state.sessions):
        if s.get("event") == "start" and s.get("device_id"):
            return str(s["device_id"]), str(s.get("firmware_build_id", ""))
    h = state.header
    return (str(h["device_id"]), str(h.get("firmware_build_id", ""))) if h.get("device_id") else None


def compare_urls(journal_url: DeviceUrl, url: DeviceUrl) -> str:
    """How a resume's device URL relates to the journal's: "same", "neutral" (only options that change no data
    differ), or "other" (another port or URL: the device's identity decides after HELLO). Refuses another value of
    an option that changes the data (sim://'s seed) with the fix."""
    if url == journal_url:
        return "same"
    if device_key(url) == device_key(journal_url):
        return "neutral"
    if (url.scheme, url.target) == (journal_url.scheme, journal_url.target):
        changed = [k for k in journal_url.changed_options(url) if k in dict(device_key(url)[2])
                   or k in dict(device_key(journal_url)[2])]
        raise SetupError(f"device {url} differs from the journal's {journal_url} in {', '.join(changed)}, which "
                         f"changes the data; resume with --device {journal_url} (or start a new campaign)")
    return "other"


def identity_mismatch(known: tuple[str, str] | None, info: Info | None, url: DeviceUrl) -> str | None:
    """A refusal line when the connected device is not the one the campaign ran on (None when it is, or unknown)."""
    if known is None or info is None:
        return None
    device_id, build = known
    if info.device_id != device_id:
        return (f"device {url} is {info.device_id} (firmware {info.firmware_build_id}), but this campaign ran on "
                f"{device_id} (firmware {build}); connect that controller and resume with its port (`finbench ports` "
                "shows serial numbers and /dev/serial/by-id paths), or start a new campaign for this one")
    if build and info.firmware_build_id != build:
        return (f"device {url} ({device_id}) now runs firmware {info.firmware_build_id}, but this campaign ran on "
                f"firmware {build}; flash {build} back, or start a new campaign (its data would mix two builds)")
    return None


def resume(out_dir: Path, campaign_path: Path | None, device: str | None, yes: bool, ui: UI,
           open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
           clear_fault: bool = False, observers: list[Any] | None = None, interactive: bool = True,
           live_view: Callable[[Path, int], Any] | None = None) -> Outcome:
    """`finbench resume`: exactly the gaits not done, after checking campaign, device identity and material."""
    lock = _lock(out_dir, "resume")  # one writer: a resume while a run is active is refused, touching nothing
    try:
        with logs.CampaignLog() as clog:  # DIR/finbench.log, once the resume is accepted (with what was said before)
            return _resume(out_dir, campaign_path, device, yes, ui, open_link, confirm, now, clear_fault, observers,
                           interactive, live_view, clog)
    finally:
        lock.release()


def _resume(out_dir: Path, campaign_path: Path | None, device: str | None, yes: bool, ui: UI,
            open_link: Callable[[DeviceUrl], Link], confirm: Callable[[str], bool], now: dt.datetime,
            clear_fault: bool, observers: list[Any] | None, interactive: bool,
            live_view: Callable[[Path, int], Any] | None, clog: logs.CampaignLog) -> Outcome:
    state = jn.read(out_dir)
    h = state.header
    copy = out_dir / CAMPAIGN_COPY
    if campaign_path is None and not copy.exists():  # the copy `finbench run` wrote of the campaign file
        sha = f" (sha256 {h['campaign_sha256'][:12]})" if h.get("campaign_sha256") else ""
        raise SetupError(f"{copy}: this campaign's copy of its campaign file is missing; restore it from the original "
                         f"campaign TOML{sha} (or pass that file: --campaign FILE), or start a new campaign with "
                         "`finbench run`")
    c = cp.load(campaign_path or copy)
    if c.source_sha256 != h["campaign_sha256"]:
        raise SetupError(f"{campaign_path or copy} differs from the campaign file this campaign started with "
                         f"(sha256 {h['campaign_sha256'][:12]}); resume with the original file")
    journal_url = DeviceUrl.parse(current_device(state))
    url = DeviceUrl.parse(device) if device is not None else journal_url
    relation = compare_urls(journal_url, url)
    if relation == "same":
        url = journal_url  # the same URL (options in another order): the journal keeps its spelling
    c = cp.parse(c.source_text, str(copy), url.text)
    if c.material != h["material"]:
        raise SetupError(f"campaign material {c.material} differs from the journal's {h['material']}")
    check_material(c, url)
    check_url(url)
    steps = cp.plan(c)
    if pn.adaptive(c):
        known = {s.gait_id for s in steps}
        if any(gait_id not in known for gait_id in state.gaits):
            raise SetupError(f"{out_dir}: the journal's gaits are not the campaign's candidates; was the software "
                             "changed?")
    elif [s.gait_id for s in steps] != [e.gait_id for e in sorted(state.gaits.values(), key=lambda e: e.index)]:
        raise SetupError(f"{out_dir}: the planned gaits no longer match the journal; was the software changed?")
    adopt = _verify(out_dir, state)
    calibration = resume_calibration(out_dir, h, c, now, ui)
    checklist(c, yes, confirm, interactive)
    observers = observers if observers is not None else []  # the caller's list: it closes what is added (--view)
    journal = jn.Journal(out_dir)
    runner = Runner(Context(c, out_dir, url, calibration, open_link, ui, observers, clear_fault=clear_fault),
                    journal, state)
    runner.calibration_override = str(h.get("calibration_override", ""))
    failure = _connect(runner)
    try:
        return _resume_connected(c, out_dir, state, steps, journal_url, url, relation, adopt, journal, runner,
                                 failure, ui, live_view, now, clog)
    except BaseException:
        runner.disconnect()  # _run disconnects once it runs; a refusal or an error before it does it here
        raise


def _resume_connected(c: cp.Campaign, out_dir: Path, state: jn.JournalState, steps: list[cp.GaitStep],
                      journal_url: DeviceUrl, url: DeviceUrl, relation: str, adopt: list[tuple[jn.GaitEntry, Path]],
                      journal: jn.Journal, runner: Runner, failure: BaseException | None, ui: UI,
                      live_view: Callable[[Path, int], Any] | None, now: dt.datetime,
                      clog: logs.CampaignLog) -> Outcome:
    """resume(), once the device answered (or did not): its identity, adoption, the journal's notes, the run."""
    observers = runner.ctx.observers
    info = runner.device.info if runner.device is not None else None
    refusal = identity_mismatch(journal_identity(state), info, url)
    if refusal:
        raise SetupError(refusal)
    clog.open(out_dir)
    _adopt(out_dir, adopt, journal, ui)
    if relation != "same":
        why = ("options that change no data: " + ", ".join(journal_url.changed_options(url))
               if relation == "neutral" else "same device identity" if info is not None
               else "the device did not answer; its identity is checked at the next connect")
        journal.session("device", previous=journal_url.text, device=url.text, device_id=info.device_id if info else "",
                        firmware_build_id=info.firmware_build_id if info else "", reason=why, time=now.isoformat())
        _note(ui, f"device {journal_url} -> {url}: accepted ({why}); noted in the journal")
    remaining = {e.gait_id for e in state.remaining()}
    journal.session("resume", remaining=len(remaining), time=now.isoformat())
    log.info("resume %s on %s: %d gaits to run", out_dir, url, len(remaining))
    todo: Any = [s for s in steps if s.gait_id in remaining]
    if pn.adaptive(c):  # the planner is rebuilt from the journal and goes on with its sequence
        todo = _planned(runner, c, out_dir)
    _add_view(live_view, observers, out_dir, c, todo, url, ui)
    return _run(runner, todo, failure, journal, out_dir, url)


def resume_calibration(out_dir: Path, h: dict[str, Any], c: cp.Campaign, now: dt.datetime,
                       ui: UI) -> cal.Calibration:
    """The calibration the campaign started with: its copy in DIR (checked against the journal's sha256), recorded
    under the original file's name; its age judged at the campaign's start, with a warning if it is stale now."""
    name = h.get("calibration_copy")
    if not name:
        if h.get("calibration", "nominal") == "nominal":
            ui.warn("no calibration file in the campaign: recording with the nominal ADC scaling")
            return cal.nominal()
        # a campaign started before copies were kept: its own path (a relative one: the campaign file's folder)
        path = Path(h["calibration"])
        if not path.is_absolute() and not path.exists() and Path(h.get("campaign_file", "")).is_absolute():
            path = Path(h["campaign_file"]).parent / path
        calibration = cal.load(path)
    else:
        path = out_dir / name
        if not path.exists():
            raise SetupError(f"{path}: the calibration copy of this campaign is missing; restore it (sha256 "
                             f"{h['calibration_sha256'][:12]}) from a backup of the campaign directory")
        if sha256_of(path) != h.get("calibration_sha256"):
            raise SetupError(f"{path}: differs from the calibration this campaign started with (sha256 "
                             f"{str(h.get('calibration_sha256'))[:12]}); restore the original copy")
        calibration = dataclasses.replace(cal.load(path), source=h["calibration"])
    started = dt.datetime.fromisoformat(h["created"]) if h.get("created") else now
    cal.check_age(calibration, started, c.calibration_max_age_days, c.calibration_on_stale)
    stale = cal.check_age(calibration, now, c.calibration_max_age_days, "warn")
    if stale:
        ui.warn(f"{stale} (the campaign keeps the calibration it started with)")
    return calibration


def _connect(runner: Runner) -> BaseException | None:
    """Connect (with the reconnect backoff when the link is not there yet); the exception that stopped it, or
    None. A refusal or a latched device is handed to _run, which journals and halts as before."""
    try:
        try:
            runner.connect()  # with clear_fault: a latched device is cleared (bench.session)
        except DeviceLost:
            runner.reconnect()
    except (DeviceError, TransportError, OSError) as exc:  # DeviceFaulted is a DeviceError
        return exc
    return None


def _verify(out_dir: Path, state: jn.JournalState) -> list[tuple[jn.GaitEntry, Path]]:
    """Done files must be intact (refused otherwise); the final-name files of gaits not done, to adopt or set aside."""
    leftovers = []
    for entry in state.gaits.values():
        path = out_dir / final_name(entry.gait_id)
        if entry.state == "done":
            if not path.exists():
                raise SetupError(f"{path}: the journal says done but the file is missing; restore it from a "
                                 "backup (or mark the gait pending by hand) before resuming")
            if sha256_of(path) != entry.sha256:
                raise SetupError(f"{path}: checksum differs from the journal; the finished file was altered")
        elif path.exists():
            leftovers.append((entry, path))
    return leftovers


def _adopt(out_dir: Path, leftovers: list[tuple[jn.GaitEntry, Path]], journal: jn.Journal, ui: UI) -> None:
    """A complete file the journal missed (killed after rename) is adopted; an unreadable one set aside."""
    for entry, path in leftovers:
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


def _add_view(live_view: Callable[[Path, int], Any] | None, observers: list[Any], out_dir: Path, c: cp.Campaign,
              todo: list[cp.GaitStep] | pn.PlannedSteps, url: DeviceUrl, ui: UI) -> None:
    """The live view (`--view`), told how many samples to expect (it says where an .rrd goes and how big; an
    adaptive campaign: its budget of the table's first candidates, the gaits are not chosen yet)."""
    if live_view is None:
        return
    from bench.estimate import estimate

    if isinstance(todo, pn.PlannedSteps):
        todo = pn.candidates(todo.steps)[:pn.budget_gaits(c, len(pn.candidates(todo.steps)))]

    view = live_view(out_dir, estimate(c, todo, url).samples)
    observers.append(view)
    line = getattr(view, "where", "")
    if line:
        _note(ui, line)


def _note(ui: UI, line: str) -> None:
    note = getattr(ui, "note", None)
    if note is not None:
        note(line)
    else:
        log.info(line)


def _planned(runner: Runner, c: cp.Campaign, out_dir: Path) -> pn.PlannedSteps:
    """An adaptive campaign's steps: its planner (imported by name) asked after each gait (bench.planner)."""
    steps = cp.plan(c)
    return pn.PlannedSteps(None, steps, runner.journal, runner.state, out_dir, runner.idle,
                           make=lambda: pn.load_planner(c, steps))


def _run(runner: Runner, steps: list[cp.GaitStep] | pn.PlannedSteps, failure: BaseException | None, journal: jn.Journal,
         out_dir: Path, url: DeviceUrl) -> Outcome:
    ui, state = runner.ctx.ui, runner.state
    if isinstance(steps, pn.PlannedSteps):
        ui.start(int(state.header.get("budget_gaits", 0)), len(pn.plan_records(state, "measured")))
    else:
        ui.start(len(state.gaits), len(state.gaits) - len(steps))
    try:
        try:
            if failure is not None:
                raise failure
            info = runner.device.info if runner.device else None
            journal.session("start", device=url.text, device_id=info.device_id if info else "",
                            firmware_build_id=info.firmware_build_id if info else "",
                            todo=len(steps) if isinstance(steps, list) else steps.todo())
            result = runner.run(steps)
        except CampaignHalted as exc:
            runner.stop_actuators()
            journal.session("halted", reason=str(exc), guard=exc.guard, wasted_s=round(exc.wasted_s, 3),
                            attempts=exc.attempts)
            return _halt(journal, out_dir, f"campaign halted by the stop guard: {exc}; {duration(exc.wasted_s)} of "
                                           f"tank time in {exc.attempts} attempts produced nothing kept", 2)
        except DeviceFaulted as exc:
            runner.stop_actuators()
            if exc is failure:  # latched at connect: the runner never ran, so the journal is told here
                journal.session("fault", reason=str(exc), at="connect")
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
        return _outcome("stopped", f"stopped by the operator: {summary}; `finbench resume {out_dir}` continues", 3)
    if final.complete:
        return _outcome("finished", f"campaign complete: {summary}", 0)
    if isinstance(steps, pn.PlannedSteps) and steps.stopped is not None and all(
            e.state in ("done", "failed", "skipped") for e in final.gaits.values()):
        # the planner ended it: its failed gaits were replaced by others (they spend no budget), none is re-run
        return _outcome("finished", f"campaign complete ({steps.stopped.rule}): {summary}; the failed gaits were "
                                    "replaced by the planner's next choices", 0)
    return _outcome("finished", f"campaign ran to the end with gaits not done: {summary}; `finbench resume "
                                f"{out_dir}` re-runs them", 1)


def _outcome(result: str, line: str, code: int) -> Outcome:
    (log.info if code == 0 else log.warning)(line, extra=logs.SHOWN)
    return Outcome(result, line, code)


def _halt(journal: jn.Journal, out_dir: Path, line: str, code: int) -> Outcome:
    journal.close()
    return _outcome("halted", f"{line}; the journal is consistent: `finbench resume {out_dir}` continues", code)


def _write_atomic(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")  # unique per process
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
