"""Campaign runner: per gait rest, tare, SET_GAIT, START, record, STOP; retries, reconnects, faults, interrupts.

The device is driven through bench.session (connect, commands, the fault watch: DeviceFaulted); the runner adds the
campaign's side: sample accounting, recording, the journal, reconnects with backoff and the operator's Ctrl-C.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from bench import journal as jn
from bench.calibration import Calibration
from bench.campaign import Campaign, GaitStep, tare_due
from bench.device import Device, DeviceLost, Received
from bench.session import LATCHED_STATES, DeviceFaulted, Session
from bench.transport import DeviceUrl, Link, TransportError
from domain.recording.timeline import Timeline, at_connect
from domain.recording.writer import Finished, GaitRecorder, session_metadata
from protocol.messages import Event, EventKind, Samples, State, TareResult

REPLY_TIMEOUT_S = 5.0  #: wall seconds for an ACK / INFO / STATUS before the link counts as lost
STALL_S = 5.0  #: wall seconds without any sample before the link counts as lost
BACKOFF_S = (0.5, 1.0, 2.0, 4.0, 8.0, 8.0)  #: reconnect waits; after the last one the campaign halts
#: the link-dead detector: this many attempts in a row lost to the link (reconnected each time, never a gait done
#: between them) halt the campaign, resumable, instead of re-running the gait for ever
LINK_DEAD_LOSSES = 3
#: the fix named when the device is latched in FAULT / ESTOP at connect
RESUME_FIX = "clear the cause, then `finbench resume DIR --clear-fault`"

__all__ = ["Attempt", "CampaignHalted", "Context", "DeviceFaulted", "OperatorStop", "Runner", "SampleLoss", "UI"]


class OperatorStop(RuntimeError):
    """The operator chose to stop now."""


class CampaignHalted(RuntimeError):
    """The stop guard halted the campaign (failed gaits in a row, or a dead link); resumable. `wasted_s`: device
    seconds of the attempts that produced nothing kept, `attempts` their count, `guard` which rule fired."""

    def __init__(self, message: str, guard: str, wasted_s: float, attempts: int) -> None:
        super().__init__(message)
        self.guard, self.wasted_s, self.attempts = guard, wasted_s, attempts


class SampleLoss(RuntimeError):
    """A gait lost more samples than the campaign allows."""


class UI(Protocol):
    """What the runner tells people and asks them (bench.progress implements it for a terminal)."""

    def start(self, total: int, done: int) -> None: ...
    def gait(self, step: GaitStep, attempt: int) -> None: ...
    def advance(self, step: GaitStep, state: str) -> None: ...
    def warn(self, line: str) -> None: ...
    def interrupted(self) -> str | None: ...  # None (no interrupt), "finish" or "stop"
    def close(self) -> None: ...


@dataclass
class Context:
    """Everything a run needs besides the gait list."""

    campaign: Campaign
    out_dir: Path
    device_url: DeviceUrl
    calibration: Calibration
    open_link: Callable[[DeviceUrl], Link]
    ui: UI
    observers: list[Callable[[GaitStep, Received], None]] = field(default_factory=list)
    sleep: Callable[[float], None] = time.sleep
    clear_fault: bool = False  #: CLEAR_FAULT a latched device at the first connect (`resume --clear-fault`)


@dataclass
class Attempt:
    """Sample accounting and state of one gait attempt."""

    first_index: int | None = None
    last_index: int = -1
    received: int = 0
    device_us: int = 0  #: device time of the newest sample
    last_sample_wall: float = field(default_factory=time.monotonic)
    done: bool = False
    tare: TareResult | None = None
    dropped_device: int = 0
    blocks: list[tuple[int, int]] = field(default_factory=list)  #: (first_index, count) of each SAMPLES block
    gait_start: int | None = None  #: sample index at GAIT_STARTED
    gait_end: int | None = None  #: sample index at GAIT_DONE / STOPPED

    def expected(self) -> int:
        return 0 if self.first_index is None else self.last_index - self.first_index + 1

    def gait_loss(self) -> tuple[int, int]:
        """(samples lost, samples expected) between GAIT_STARTED and GAIT_DONE: the data the analysis uses."""
        if self.gait_start is None or self.gait_end is None:
            return self.expected() - self.received, self.expected()
        lo, hi = self.gait_start, self.gait_end
        got = sum(max(0, min(hi, f + n - 1) - max(lo, f) + 1) for f, n in self.blocks)
        return (hi - lo + 1) - got, hi - lo + 1


class Runner:
    """Runs gait steps against one device, recording each to MCAP and keeping the journal."""

    def __init__(self, ctx: Context, journal: jn.Journal, state: jn.JournalState) -> None:
        self.ctx, self.journal, self.state = ctx, journal, state
        self.session: Session | None = None
        self._clear_fault = ctx.clear_fault
        self.step: GaitStep | None = None
        self.attempt = Attempt()
        self.recorder: GaitRecorder | None = None
        self.stop_after_gait = False
        self.ran = 0
        self._dropped_at_start = 0  #: the device's STATUS.samples_dropped when the current attempt began
        # the stop guard's counters: failed gaits and link losses in a row, and the device time they cost
        self.failed_in_a_row = 0
        self.losses_in_a_row = 0
        self.wasted_s = 0.0
        self.wasted_attempts = 0
        self.last_link_errors: dict[str, int] = {}  #: decoder error counts of the latest finished attempt
        self.calibration_override = ""  #: a wrong-board calibration used with --accept-calibration (recorded)
        self.timeline: Timeline | None = None  #: the recordings' timeline, fixed at the session's start (connect)
        self._log_end_ns = 0  #: the newest log time recorded (a new timeline starts after it)

    # ------------------------------------------------------------------ connection

    @property
    def device(self) -> Device | None:
        """The connected device (None while disconnected)."""
        return None if self.session is None else self.session.device

    def connect(self) -> None:
        """Open the session (bench.session: HELLO/INFO, a latched device refused or, once, cleared, STOP, CONFIGURE
        at the campaign's rates)."""
        c = self.ctx.campaign
        self.session = Session.open(
            self.ctx.device_url, handler=self._on_message, open_link=self.ctx.open_link,
            keepalive_s=min(0.1, c.watchdog_ms / 4000), reply_timeout_s=REPLY_TIMEOUT_S,
            sample_rate_hz=c.sample_rate_hz, block_samples=c.block_samples, watchdog_ms=c.watchdog_ms,
            clear_fault=self._clear_fault, fix=RESUME_FIX)
        status = self.session.status_at_connect
        assert status is not None
        if status.state in LATCHED_STATES:
            info = self.session.info
            self.ctx.ui.warn(f"device {info.device_id if info else ''} was in {State(status.state).name}: "
                             "cleared (--clear-fault)")
        self._clear_fault = False
        self._dropped_at_start = status.samples_dropped
        self.timeline = at_connect(status.device_time_us, time.time_ns(), self.timeline, self._log_end_ns)

    def reconnect(self) -> None:
        """Reopen the link with backoff; raise DeviceLost after the last try."""
        self.disconnect()
        for wait in BACKOFF_S:
            self.ctx.ui.warn(f"link to {self.ctx.device_url} lost; reconnecting in {wait:g} s")
            self.ctx.sleep(wait)
            try:
                self.connect()
                self.ctx.ui.warn("reconnected")
                return
            except (DeviceLost, OSError, TransportError) as exc:  # TransportError: the port is not back yet
                self.ctx.ui.warn(f"reconnect failed: {exc}")
        raise DeviceLost(f"{self.ctx.device_url}: still unreachable after {len(BACKOFF_S)} tries; check the cable "
                         "and the port, then `finbench resume DIR`")

    def disconnect(self) -> None:
        if self.session is not None:
            self.session.close()
            self.session = None

    def idle(self, work: Callable[[], Any]) -> Any:
        """Run `work` (an adaptive campaign's planner, bench.planner) while the device rests between gaits: in a
        worker thread, with this thread servicing the link (heartbeats, keep-alives) so the device's watchdog and
        fin-sim's lockstep grace never see a silent host. Frames taken here are not recorded (no gait is open)."""
        if self.session is None:
            return work()
        with ThreadPoolExecutor(max_workers=1, thread_name_prefix="planner") as pool:
            future = pool.submit(work)
            try:
                while not future.done():
                    self.session.next(timeout=0.02)
            except (DeviceLost, OSError, TransportError):
                pass  # the next gait's attempt finds the lost link and reconnects
            return future.result()

    def stop_actuators(self) -> None:
        """Best effort STOP (the device ramps out); errors are swallowed: the link may already be gone."""
        if self.session is not None:
            self.session.stop_quietly()

    # ------------------------------------------------------------------ messages

    def _on_message(self, r: Received) -> None:
        """The session's handler: every frame taken is recorded and counted, then observed (the session's fault
        watch runs after it, so a fault frame is in the attempt's file)."""
        m, a = r.message, self.attempt
        if self.recorder is not None:
            self.recorder.frame(m, r.time_ns)
        if isinstance(m, Samples):
            n = len(m.samples)
            if n:
                if a.first_index is None:
                    a.first_index = m.first_index
                a.last_index = max(a.last_index, m.first_index + n - 1)
                a.received += n
                a.blocks.append((m.first_index, n))
                a.device_us = m.t0_us + (n - 1) * m.period_us
                a.last_sample_wall = time.monotonic()
        elif isinstance(m, Event):
            if m.kind == EventKind.GAIT_STARTED:
                a.gait_start = m.sample_index
            elif m.kind in (EventKind.GAIT_DONE, EventKind.STOPPED):
                a.done = True
                a.gait_end = m.sample_index if a.gait_end is None else a.gait_end
        elif isinstance(m, TareResult):
            a.tare = m
        if self.step is not None:
            for observer in self.ctx.observers:
                observer(self.step, r)

    def _pump(self) -> None:
        """Takes the next frame (one HEARTBEAT per SAMPLES block, by bench.device), then stall and Ctrl-C checks."""
        assert self.session is not None
        self.session.next(timeout=0.1)
        if time.monotonic() - self.attempt.last_sample_wall > STALL_S:
            raise DeviceLost(f"no samples for {STALL_S:g} s")
        answer = self.ctx.ui.interrupted()
        if answer == "stop":
            raise OperatorStop("stopped by the operator")
        if answer == "finish":
            self.stop_after_gait = True

    def _wait(self, until: Callable[[], bool], device_limit_s: float, what: str) -> None:
        start = self.attempt.device_us
        while not until():
            self._pump()
            if self.attempt.device_us - start > device_limit_s * 1e6:
                raise DeviceLost(f"{what} did not happen within {device_limit_s:g} s of device time")

    def _wait_device(self, seconds: float) -> None:
        """Consumes frames for `seconds` of device time, counted from the newest sample (or the attempt's first)."""
        while self.attempt.first_index is None:  # device time is known from the first sample on (_pump: stalls)
            self._pump()
        start = self.attempt.device_us
        self._wait(lambda: self.attempt.device_us - start >= seconds * 1e6, seconds + 60, "rest")

    # ------------------------------------------------------------------ one gait

    def metadata(self, step: GaitStep) -> dict[str, Any]:
        c, info = self.ctx.campaign, self.device.info if self.device else None
        return {
            "campaign_id": c.campaign_id, "material": c.material, "fin_id": c.fin_id, "operator": c.operator,
            "gait": step.to_dict(), "gait_id": step.gait_id,
            **session_metadata(info, self.ctx.device_url.text, self.ctx.calibration.to_dict()),
            "sample_rate_hz": str(c.sample_rate_hz), "campaign": c.to_dict(),
            **({"calibration_override": self.calibration_override} if self.calibration_override else {}),
        }

    def record_gait(self, step: GaitStep, attempt: int = 1) -> tuple[Finished, Attempt]:
        """One attempt: rest, tare, SET_GAIT, START, cycles, settle, STOP. Returns the finished file."""
        c = self.ctx.campaign
        self.step, self.attempt = step, Attempt()
        rec = GaitRecorder(self.ctx.out_dir, step.gait_id, self.metadata(step),
                           {"campaign.toml": ("application/toml", c.source_text.encode())},
                           timeline=self.timeline, calibrated_hz=c.calibrated_hz)
        self.recorder = rec
        session = self.session
        assert session is not None
        session.device.tap = rec.raw
        can_frames = self._capture_can()
        errors_at_start = self._link_errors_since({})
        try:
            rec.gait(step.to_dict(), c.cycles, time.time_ns())
            self._wait_device(c.rest_s)
            if tare_due(c, self.ran):
                session.tare(c.tare_samples)
                self._wait(lambda: self.attempt.tare is not None, c.tare_samples / c.sample_rate_hz + 30, "TARE")
            g = step.gait
            session.set_gait(g, c.cycles)
            self.attempt.done = False
            session.start()
            self._wait(lambda: self.attempt.done, (c.cycles + 3) / g.frequency_hz + 30, "GAIT_DONE")
            self._wait_device(c.settle_s)
            session.stop()
            status = session.status(in_order=True)  # takes what STOP's wait left queued: in this gait's file
            a = self.attempt
            lost = a.expected() - a.received
            a.dropped_device = status.samples_dropped - self._dropped_at_start
            self._dropped_at_start = status.samples_dropped
            stats = {**self._link_errors_since(errors_at_start),
                     "samples_expected": a.expected(), "samples_received": a.received, "samples_lost": lost,
                     "samples_dropped_device": a.dropped_device}
            rec.link_stats(stats, time.time_ns())
            self.last_link_errors = {k: int(v) for k, v in stats.items()
                                     if k in ("crc", "framing", "length", "sequence_gap") and v}
            self._record_can(rec, can_frames)
            gait_lost, gait_expected = a.gait_loss()
            if lost:
                self.ctx.ui.warn(f"{step.gait_id}: {lost} of {a.expected()} samples missing "
                                 f"({gait_lost} inside the gait)")
            if gait_expected and gait_lost / gait_expected > c.max_sample_loss:
                raise SampleLoss(f"lost {gait_lost} of {gait_expected} samples during the gait "
                                 f"({gait_lost / gait_expected:.2%} > {c.max_sample_loss:.2%})")
            return rec.finish(), a
        except (SampleLoss, DeviceFaulted):
            self._keep_failed(rec, attempt)
            raise
        finally:
            self._stop_can_capture(can_frames)
            if self.device is not None:
                self.device.tap = None
            self.recorder = None
            self._log_end_ns = max(self._log_end_ns, rec.log_end_ns)
            self.step = None
            if not rec._closed:
                rec.abort()

    def _capture_can(self) -> queue.SimpleQueue | None:
        """Over can://, collect the bus's raw frames (python-can's Notifier thread puts, the runner drains)."""
        mux = self.device.link.mux if self.device else None
        if mux is None:
            return None
        frames: queue.SimpleQueue = queue.SimpleQueue()
        mux.captures.append(frames.put)
        return frames

    def _record_can(self, rec: GaitRecorder, frames: queue.SimpleQueue | None) -> None:
        """Write the gait's captured CAN frames into its recording's /can/frames channel."""
        while frames is not None and not frames.empty():
            frame = frames.get_nowait()
            rec.can_frame(frame, int(frame.timestamp * 1e9))

    def _stop_can_capture(self, frames: queue.SimpleQueue | None) -> None:
        mux = self.device.link.mux if self.device else None
        if mux is not None and frames is not None and frames.put in mux.captures:
            mux.captures.remove(frames.put)

    def _link_errors_since(self, before: dict[str, int]) -> dict[str, int]:
        """Decoder error counts and frames lost since `before` (an earlier result; {} for the totals)."""
        assert self.device is not None
        d = self.device.decoder
        now = {**d.errors, "frames_lost": d.frames_lost}
        return {k: v - before.get(k, 0) for k, v in now.items()}

    def _keep_failed(self, rec: GaitRecorder, attempt: int) -> None:
        """Publish a failed attempt's recording as evidence under DIR/failed/ (never under a final name)."""
        failed = self.ctx.out_dir / "failed"
        failed.mkdir(exist_ok=True)
        rec.final = failed / f"{rec.gait_id}.attempt{attempt}.mcap"
        try:
            rec.finish()
        except (OSError, ValueError):
            rec.abort()

    # ------------------------------------------------------------------ the campaign

    def run(self, steps: Iterable[GaitStep]) -> str:
        """Run `steps` in order; return "finished" or "stopped". Raises DeviceFaulted / DeviceLost to halt, and
        CampaignHalted when the stop guard fires. Gaits the journal marks skipped are never run. `steps` may be an
        adaptive campaign's planner (bench.planner.PlannedSteps: the ask/tell hook): it is asked for the next step
        after each gait is journaled done or failed, and adds that step's journal entry before yielding it."""
        entries = self.state.gaits
        for step in steps:
            entry = entries[step.gait_id]
            if entry.state == "skipped" or step.action == "skip":
                continue
            while True:
                entry.attempts += 1
                entry.state, entry.reason, entry.time = "running", "", _now()
                self.journal.update(entry)
                self.ctx.ui.gait(step, entry.attempts)
                try:
                    done, a = self.record_gait(step, entry.attempts)
                except SampleLoss as exc:
                    self.ctx.ui.warn(f"{step.gait_id}: {exc}")
                    self._wasted(self.attempt)
                    if entry.attempts > self.ctx.campaign.retries:
                        entry.state, entry.reason = "failed", f"sample loss: {exc}"
                        self.journal.update(entry)
                        self.ctx.ui.advance(step, "failed")
                        self.failed_in_a_row += 1
                        self._guard_failed_gaits(step, entry)
                        break
                    continue
                except DeviceLost as exc:
                    self._wasted(self.attempt)
                    self.losses_in_a_row += 1
                    entry.state, entry.reason = "pending", f"link lost: {exc}; re-run"
                    self.journal.update(entry)
                    self._guard_link(exc)
                    self.reconnect()
                    continue
                except DeviceFaulted as exc:
                    entry.state, entry.reason = "failed", str(exc)
                    self.journal.update(entry)
                    self.journal.session("fault", reason=str(exc), gait_id=step.gait_id)
                    raise
                except (OperatorStop, KeyboardInterrupt):
                    self.stop_actuators()
                    entry.state, entry.reason = "pending", "interrupted by the operator; re-run on resume"
                    self.journal.update(entry)
                    self.journal.session("stopped", reason="operator: stop now", gait_id=step.gait_id)
                    return "stopped"
                entry.state, entry.file, entry.sha256 = "done", done.path.name, done.sha256
                entry.samples, entry.samples_lost = a.received, a.expected() - a.received
                entry.reason, entry.time = "", _now()
                self.journal.update(entry)
                self.ran += 1
                self.failed_in_a_row = self.losses_in_a_row = self.wasted_attempts = 0
                self.wasted_s = 0.0
                self.ctx.ui.advance(step, "done")
                break
            if self.stop_after_gait:
                self.journal.session("stopped", reason="operator: finish the gait, then stop")
                return "stopped"
        self.journal.session("finished")
        return "finished"

    # ------------------------------------------------------------------ the stop guard

    def _wasted(self, a: Attempt) -> None:
        """Counts an attempt that produced nothing kept: its device time (first to last sample)."""
        self.wasted_attempts += 1
        if a.first_index is not None:
            self.wasted_s += a.expected() / self.ctx.campaign.sample_rate_hz

    def _guard_failed_gaits(self, step: GaitStep, entry: jn.GaitEntry) -> None:
        """max_consecutive_failed_gaits failed gaits in a row: halt, naming what failed and what to check."""
        limit = self.ctx.campaign.max_consecutive_failed_gaits
        if not limit or self.failed_in_a_row < limit:
            return
        errors = self.last_link_errors
        if errors:
            check = ("the link corrupts frames (" + ", ".join(f"{k} {v}" for k, v in sorted(errors.items()))
                     + " in the last attempt): check the USB cable, hub and connector, keep the cable away from "
                       "the motor leads, then resume")
        else:
            check = ("samples went missing without link errors: check that the host keeps up (load, USB power "
                     "saving) and the controller's sample rate, then resume")
        raise CampaignHalted(f"{self.failed_in_a_row} gaits failed in a row (last {step.gait_id}: {entry.reason}); "
                             f"{check}", "max_consecutive_failed_gaits", self.wasted_s, self.wasted_attempts)

    def _guard_link(self, exc: Exception) -> None:
        """The link-dead detector: LINK_DEAD_LOSSES attempts in a row lost to the link, none finished between."""
        if self.losses_in_a_row < LINK_DEAD_LOSSES:
            return
        raise CampaignHalted(f"link dead: lost {self.losses_in_a_row} times in a row with no gait finished "
                             f"(last: {exc}); check the cable, the port and the controller's power, then resume",
                             "link_dead", self.wasted_s, self.wasted_attempts)


def _now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
