"""The closed loop's plant on a device (hardware in the loop): each cycle's gait by SET_GAIT on the running fin.

`DevicePlant.run_cycle(gait)` sends the gait through the device session (bench.session: the first call TARE,
SET_GAIT, START; later calls SET_GAIT while RUNNING, which the firmware applies at the next cycle boundary and reports
with EVENT GAIT_STARTED naming that cycle), then takes frames until that cycle has ended and returns its measured
means: thrust from load_x and power P = V (I_stroke + I_pitch) (paper Eq. 2), in units through the calibration
(domain.calibration.channel_constants; bench.calibration.nominal() by default) with the load-cell zeros from the TARE
taken before the start. Against the simulated bench the cycle's SIM_TRUTH is kept beside the measurement
(`DeviceCycle.truth_*`). A device fault raises bench.session.DeviceFaulted, as in a campaign.

Timing: the next gait is known only after this cycle's measurement, and by then the device has begun the next
cycle with the gait it holds (in lockstep fin-sim runs a window of blocks ahead of the host). So a SET_GAIT lands
in that cycle and takes effect at the boundary after it: the device runs one *hold* cycle (the previous gait,
unblended) between measured cycles. Every measured cycle ran the gait the selector chose (blended in over its first
quarter cycle, as the firmware does). Hold cycles are counted in `DeviceCycle.hold_cycles`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from bench.calibration import Calibration, nominal
from bench.device import Device, DeviceError, DeviceLost, Received
from bench.session import Session
from bench.transport import DeviceUrl, TransportError
from domain.calibration import channel_constants
from domain.gait import Gait
from protocol.messages import Event, EventKind, Samples, SimTruth, TareResult

#: the device watchdog the closed loop configures (ms): a campaign's default (bench.campaign), not the firmware's
#: 250 ms: between two cycles the host decides the next gait, and on a loaded 2-core machine its process can be
#: scheduled out for ~0.3 s (measured with an LSTM loop beside four busy processes: the 250 ms watchdog tripped)
WATCHDOG_MS = 1000


@dataclass(frozen=True)
class DeviceCycle:
    """One measured device cycle: which cycle, its gait, the measured means, SIM_TRUTH (None on a real bench)."""

    device_cycle: int
    gait: tuple[float, float, float, float, int]
    thrust_n: float
    power_w: float
    samples: int
    hold_cycles: int
    truth_thrust_n: float | None
    truth_power_w: float | None
    device_time_us: int

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (a CSV/JSON row)."""
        return asdict(self)


class _Scale:
    """Raw counts -> thrust (N) and power (W) with a calibration and the load-cell zero from a TARE."""

    def __init__(self, calibration: dict[str, Any], tare: TareResult | None) -> None:
        self.gain = {k: channel_constants(calibration, k) for k in
                     ("load_x", "stroke_current", "pitch_current", "supply")}
        if tare is not None and tare.samples > 0:
            self.gain["load_x"] = (self.gain["load_x"][0], float(tare.offset_x))

    def units(self, raw: np.ndarray, name: str) -> np.ndarray:
        gain, offset = self.gain[name]
        return (raw[name].astype(np.float64) - offset) * gain

    def thrust_power(self, raw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per-sample thrust and electrical power."""
        v = self.units(raw, "supply")
        return self.units(raw, "load_x"), v * (self.units(raw, "stroke_current") + self.units(raw, "pitch_current"))


class DevicePlant:
    """The loop's Plant over a device session (bench.session.Session): one selector gait per measured device cycle."""

    def __init__(self, session: Session, calibration: Calibration | dict[str, Any] | None = None,
                 tare_samples: int = 500, frame_timeout_s: float = 10.0,
                 on_frame: Callable[[Received], None] | None = None) -> None:
        cal = nominal() if calibration is None else calibration
        self.calibration = cal.to_dict() if isinstance(cal, Calibration) else cal
        self.session = session
        session.handler = self._on
        self.tare_samples = tare_samples
        self.frame_timeout_s = frame_timeout_s
        self.on_frame = on_frame
        self.cycles: list[DeviceCycle] = []
        self.started = False
        self._scale: _Scale | None = None
        self._truth: dict[int, SimTruth] = {}
        self.truth_seen = False  #: a SIM_TRUTH arrived: the simulated bench
        self._acc: dict[int, list[np.ndarray]] = {}
        self._newest_cycle = 0
        self._device_us = 0
        self._started_cycle: int | None = None
        self._tare: TareResult | None = None

    @classmethod
    def open(cls, url: str | DeviceUrl, watchdog_ms: int = WATCHDOG_MS, **kwargs: Any) -> DevicePlant:
        """Opens the device a URL names (sim://MATERIAL, a serial port, replay://...) and connects the session
        (bench.session: HELLO/INFO, a latched device refused, CONFIGURE every channel at the rates its INFO gives,
        with the watchdog at `watchdog_ms`)."""
        # the closed loop's pacing: frames that arrive before a command's ACK are taken as they come (take_replies)
        session = Session.attach(url, take_replies=True, reply_timeout_s=kwargs.get("frame_timeout_s", 10.0))
        plant = cls(session, **kwargs)  # its frame handler sees the session from HELLO on
        session.connected(watchdog_ms=watchdog_ms)
        return plant

    @property
    def device(self) -> Device:
        """The session's device (its INFO, its raw tap)."""
        return self.session.device

    @property
    def nacks(self) -> int:
        """Commands the device refused."""
        return self.session.nacks

    # ------------------------------------------------------------------ frames

    def _next(self) -> Received:
        """The next frame, taken through _on and the session's fault watch (DeviceFaulted)."""
        r = self.session.next(timeout=self.frame_timeout_s)
        if r is None:
            raise DeviceLost(f"no frame from the device within {self.frame_timeout_s:g} s")
        return r

    def _on(self, r: Received) -> None:
        """The session's handler: the frame hook (recorder), then the cycle's samples, SIM_TRUTH, GAIT_STARTED."""
        m = r.message
        if self.on_frame is not None:
            self.on_frame(r)
        if isinstance(m, Samples) and len(m.samples):
            self._device_us = m.t0_us + (len(m.samples) - 1) * m.period_us
            cyc = m.samples["cycle"].astype(np.int64)
            for c in np.unique(cyc):
                if c >= 1:
                    self._acc.setdefault(int(c), []).append(m.samples[cyc == c])
            self._newest_cycle = max(self._newest_cycle, int(cyc.max()))
        elif isinstance(m, SimTruth):
            self._truth[m.cycle] = m
            self.truth_seen = True
        elif isinstance(m, Event) and m.kind == EventKind.GAIT_STARTED:
            self._started_cycle = int(m.cycle)
        elif isinstance(m, TareResult):
            self._tare = m

    # ------------------------------------------------------------------ cycles

    def _start(self, gait: np.ndarray) -> None:
        if self.tare_samples:
            self.session.tare(self.tare_samples)
            while self._tare is None:
                self._next()
        self._scale = _Scale(self.calibration, self._tare)
        self.session.set_gait(Gait.from_row(gait))
        self._started_cycle = None
        self.session.start()
        self.started = True

    def run_cycle(self, gait: np.ndarray) -> tuple[float, float]:
        """Runs `gait` for one device cycle (from the next boundary) and returns its measured thrust (N), power (W)."""
        if not self.started:
            self._start(gait)
            target = 1  # the ramp-in is cycle 0; the gait's first steady cycle is 1
        else:
            self._started_cycle = None
            self.session.set_gait(Gait.from_row(gait))
            while self._started_cycle is None:
                self._next()
            target = self._started_cycle
        while self._newest_cycle <= target:  # a sample of the next cycle: this one's samples are all in
            self._next()
        # fin-sim sends SIM_TRUTH for a cycle just after the step that begins the next one (so possibly after the
        # block holding that step's sample): wait for it, or at most until the next cycle has ended too
        while self.truth_seen and target not in self._truth and self._newest_cycle <= target + 1:
            self._next()
        raw = np.concatenate(self._acc.pop(target))
        for c in [c for c in self._acc if c < target]:
            del self._acc[c]
        assert self._scale is not None
        thrust, power = self._scale.thrust_power(raw)
        truth = self._truth.pop(target, None)
        for c in [c for c in self._truth if c < target]:
            del self._truth[c]
        rec = DeviceCycle(target, Gait.from_row(gait).to_tuple(),
                          float(thrust.mean()), float(power.mean()), len(raw),
                          target - self.cycles[-1].device_cycle - 1 if self.cycles else 0,
                          None if truth is None else float(truth.thrust_n),
                          None if truth is None else float(truth.power_w), self._device_us)
        self.cycles.append(rec)
        return rec.thrust_n, rec.power_w

    def close(self) -> None:
        """STOP (the fin ramps out), wait for STOPPED, close the link; safe to call twice."""
        try:
            if self.started:
                self.started = False
                self.session.stop_and_wait(self.frame_timeout_s)
        except (DeviceError, TransportError):  # closing after a failure (DeviceFaulted too): the link may be gone
            pass
        finally:
            self.session.close()

    def __enter__(self) -> DevicePlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
