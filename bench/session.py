"""The device session: connect, tare, set gait, start, stop, and the fault watch over every frame taken.

The campaign runner, the calibration walk-through and the closed loop's DevicePlant all drive a device through it,
so they share one connect sequence, one fault list (FAULT_EVENTS, LATCHED_STATES) and one fault type
(DeviceFaulted); the live view sees the frames the runner takes.

- **connect**: HELLO -> INFO (VersionMismatch names both versions), GET_STATUS; a device latched in FAULT or ESTOP
  is refused with the fix, or cleared with CLEAR_FAULT when the caller says the cause is gone (`finbench resume
  --clear-fault`); a device that is running is stopped (and waited for) and an armed one disarmed; then CONFIGURE
  with every channel (domain.channels.ALL_CHANNELS) at the caller's rates, or those the INFO gives.
- **commands** (tare, set_gait, start, stop, clear_fault, command): written after the heartbeats owed, then the
  session waits for the ACK (NackError on NACK, counted in `nacks`). No heartbeat goes out for a block before it
  is taken, so against fin-sim in lockstep a script gives the same bytes at any speed (bench.device); what differs
  is when the blocks that arrive before the ACK are taken, which decides where the next command lands. By default
  (the campaign runner, calibration) they stay queued, in order, for `next()`; with `take_replies` (the closed
  loop) they are taken as they arrive, the reply too. Each caller keeps the pacing its recordings were made with,
  so they decode to the same samples and replay. SET_GAIT is built by domain.gait.Gait.
- **frames**: `next()`, `drain()` and `status(in_order=True)` hand every frame to the `handler` (the caller's
  recorder, sample accounting, observers) and then to the fault watch, which raises DeviceFaulted on EVENT FAULT /
  ESTOP / WATCHDOG_TRIP or a STATUS in FAULT / ESTOP, after the handler has recorded it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from bench import transport
from bench.device import KEEPALIVE_S, Device, DeviceError, DeviceLost, NackError, Received
from bench.transport import DeviceUrl, Link, TransportError
from domain.channels import ALL_CHANNELS
from domain.gait import Gait
from domain.recording.writer import fault_names
from protocol.messages import (
    LIMITS,
    Ack,
    ClearFault,
    Configure,
    Event,
    EventKind,
    GetStatus,
    Info,
    Nack,
    NackReason,
    Start,
    State,
    Status,
    Stop,
    Tare,
)

#: the events that end a session's work: the device stopped its actuators by itself
FAULT_EVENTS = frozenset({EventKind.FAULT, EventKind.ESTOP, EventKind.WATCHDOG_TRIP})
#: the states a device stays in until CLEAR_FAULT
LATCHED_STATES = frozenset({State.FAULT, State.ESTOP})
#: SET_GAIT.cycles for a gait that runs until the next SET_GAIT or STOP: 0 where the protocol allows it, else its
#: maximum (every SET_GAIT restarts the count, so a loop that sends one each cycle never reaches it)
RUN_ON_CYCLES = 0 if LIMITS[("SET_GAIT", "cycles")][0] == 0 else int(LIMITS[("SET_GAIT", "cycles")][1] or 1000)
#: what a person does about a latched device, when the caller does not say
CLEAR_FIX = "clear the cause, then reset the controller"
STOP_WAIT_FRAMES = 10_000  #: frames taken at most while waiting for STOPPED
REPLY_TIMEOUT_S = 10.0  #: default wall seconds for an ACK / INFO / STATUS

Handler = Callable[[Received], None]


class DeviceFaulted(DeviceError):
    """The device reported FAULT, ESTOP or a watchdog trip, or was latched in one at connect: its actuators are off
    until a person clears the cause (the campaign stops, resumable)."""


def fault_in(message: Any) -> str | None:
    """The fault a device message reports, as one line, or None: the fault watch's one rule."""
    if isinstance(message, Event) and message.kind in FAULT_EVENTS:
        return f"device reported {EventKind(message.kind).name} at cycle {message.cycle}"
    if isinstance(message, Status) and message.state in LATCHED_STATES:
        return f"device entered {State(message.state).name} ({fault_names(message.fault_flags) or 'no flags'})"
    return None


class Session:
    """A connected device (bench.device.Device) driven as the protocol's session: see the module docstring."""

    def __init__(self, device: Device, handler: Handler | None = None, take_replies: bool = False) -> None:
        self.device = device
        self.handler = handler
        self.take_replies = take_replies
        self.nacks = 0
        self.status_at_connect: Status | None = None  #: the STATUS read at connect, before anything was changed

    @classmethod
    def attach(cls, url: str | DeviceUrl, *, handler: Handler | None = None, take_replies: bool = False,
               open_link: Callable[[DeviceUrl], Link] = transport.open_link, keepalive_s: float | None = KEEPALIVE_S,
               reply_timeout_s: float = REPLY_TIMEOUT_S) -> Session:
        """Opens the link a URL names (the wall-clock keep-alive only where the link is not lockstep), not yet
        connected."""
        link = open_link(DeviceUrl.parse(url))
        device = Device.attach(link, keepalive_s=keepalive_s, reply_timeout_s=reply_timeout_s)
        return cls(device, handler, take_replies)

    @classmethod
    def open(cls, url: str | DeviceUrl, *, handler: Handler | None = None, take_replies: bool = False,
             open_link: Callable[[DeviceUrl], Link] = transport.open_link, keepalive_s: float | None = KEEPALIVE_S,
             reply_timeout_s: float = REPLY_TIMEOUT_S, **connect: Any) -> Session:
        """attach, then connect (`connect`'s keyword arguments); the link is closed again if connecting fails."""
        session = cls.attach(url, handler=handler, take_replies=take_replies, open_link=open_link,
                             keepalive_s=keepalive_s, reply_timeout_s=reply_timeout_s)
        return session.connected(**connect)

    def connected(self, **connect: Any) -> Session:
        """connect(**connect) and return the session; the link is closed if connecting fails."""
        try:
            self.connect(**connect)
        except BaseException:
            self.close()
            raise
        return self

    @property
    def info(self) -> Info | None:
        """The device's INFO (None before connect)."""
        return self.device.info

    @property
    def link(self) -> Link:
        return self.device.link

    def close(self) -> None:
        """Closes the link (stops fin-sim); safe to call twice."""
        self.device.close()

    def __enter__(self) -> Session:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------------- connect

    def connect(self, *, sample_rate_hz: int | None = None, block_samples: int | None = None,
                watchdog_ms: int | None = None, clear_fault: bool = False, fix: str = CLEAR_FIX) -> Info:
        """HELLO/INFO, the state check (a latched device: DeviceFaulted naming `fix`, or CLEAR_FAULT when
        `clear_fault`), STOP when not idle, CONFIGURE every channel (rates left None: the INFO's)."""
        info = self.device.connect()
        status = self.status_at_connect = self.device.status()
        if status.state in LATCHED_STATES:
            if not clear_fault:
                raise DeviceFaulted(f"device {info.device_id} is in {State(status.state).name} "
                                    f"({fault_names(status.fault_flags) or 'no flags'}); {fix}")
            self.clear_fault()
        elif status.state != State.IDLE:
            if status.state != State.STOPPING:
                self.stop()
            if status.state in (State.RUNNING, State.STOPPING):  # ramping out: CONFIGURE is for IDLE only
                self._take_until(_stopped, "STOPPED")
        self.command(Configure(
            sample_rate_hz=info.sample_rate_hz if sample_rate_hz is None else sample_rate_hz, channels=ALL_CHANNELS,
            block_samples=info.block_samples if block_samples is None else block_samples,
            watchdog_ms=info.watchdog_ms if watchdog_ms is None else watchdog_ms))
        return info

    # ---------------------------------------------------------------- commands

    def command(self, message: Any) -> Ack:
        """Sends a command and waits for its ACK, with the session's pacing (`take_replies`). A NACK raises
        NackError, except FAULT_LATCHED: the device faulted meanwhile, so DeviceFaulted (the fault's own frame,
        when it is queued, gives the line)."""
        try:
            return self._take_reply(message) if self.take_replies else self.device.request(message)
        except NackError as exc:
            self.nacks += 1
            if exc.nack.reason == NackReason.FAULT_LATCHED:
                self.drain()
                raise DeviceFaulted(str(exc)) from None
            raise

    def _take_reply(self, message: Any) -> Ack:
        """Sends a command and takes frames (handler, fault watch; the reply too) up to its ACK or NACK."""
        seq = self.device.send(message)
        timeout = self.device.reply_timeout_s
        while True:
            r = self.next(timeout)
            if r is None:
                raise DeviceLost(f"no frame from the device within {timeout:g} s")
            m = r.message
            if isinstance(m, Ack | Nack) and m.command == message.TYPE and m.command_seq == seq:
                if isinstance(m, Nack):
                    raise NackError(message.NAME, m)
                return m

    def tare(self, samples: int) -> None:
        """TARE over `samples` samples (its TARE_RESULT comes later, through next())."""
        self.command(Tare(samples=samples))

    def set_gait(self, gait: Gait, cycles: int = RUN_ON_CYCLES) -> None:
        """SET_GAIT for `cycles` cycles (RUN_ON_CYCLES: until the next SET_GAIT or STOP)."""
        self.command(gait.set_gait(cycles))

    def start(self) -> None:
        self.command(Start())

    def stop(self) -> None:
        """STOP: the fin ramps out (EVENT STOPPED when it is at rest)."""
        self.command(Stop())

    def stop_quietly(self) -> None:
        """Best-effort STOP; errors are swallowed: the link may already be gone."""
        try:
            self.stop()
        except (DeviceError, TransportError):
            pass

    def stop_and_wait(self, frame_timeout_s: float = REPLY_TIMEOUT_S) -> None:
        """STOP, then take frames (handler, fault watch) until the device says STOPPED or GAIT_DONE."""
        self.stop()
        self._take_until(_stopped, "STOPPED", frame_timeout_s)

    def clear_fault(self) -> None:
        """CLEAR_FAULT: FAULT or ESTOP -> IDLE (NACKed BAD_STATE when nothing is latched)."""
        self.command(ClearFault())

    # ---------------------------------------------------------------- frames

    def take(self, r: Received) -> None:
        """One frame: to the handler, then the fault watch (DeviceFaulted)."""
        if self.handler is not None:
            self.handler(r)
        fault = fault_in(r.message)
        if fault is not None:
            raise DeviceFaulted(fault)

    def next(self, timeout: float = 1.0) -> Received | None:
        """The next frame, taken (handler, fault watch), or None after `timeout` seconds."""
        r = self.device.next_received(timeout)
        if r is not None:
            self.take(r)
        return r

    def drain(self) -> list[Received]:
        """Takes every frame already read but not yet taken, without reading more."""
        frames = self.device.drain()
        for r in frames:
            self.take(r)
        return frames

    def status(self, in_order: bool = False, frame_timeout_s: float = 0.1) -> Status:
        """GET_STATUS -> STATUS. in_order: every frame up to that STATUS is taken first (the queued ones, then
        those read while waiting), so nothing read before the answer is left for later; otherwise they stay
        queued."""
        if not in_order:
            return self.device.status()
        self.drain()
        self.device.send(GetStatus())
        clock = self.device.clock
        deadline = clock() + self.device.reply_timeout_s
        while clock() < deadline:
            r = self.next(frame_timeout_s)
            if r is not None and isinstance(r.message, Status):
                return r.message
        raise DeviceLost("no STATUS answer to GET_STATUS")

    def _take_until(self, match: Callable[[Any], bool], what: str, frame_timeout_s: float | None = None) -> Any:
        timeout = self.device.reply_timeout_s if frame_timeout_s is None else frame_timeout_s
        for _ in range(STOP_WAIT_FRAMES):
            r = self.next(timeout)
            if r is None:
                raise DeviceLost(f"no frame from the device within {timeout:g} s (waiting for {what})")
            if match(r.message):
                return r.message
        raise DeviceLost(f"no {what} within {STOP_WAIT_FRAMES} frames")


def _stopped(m: Any) -> bool:
    return isinstance(m, Event) and m.kind in (EventKind.STOPPED, EventKind.GAIT_DONE)
