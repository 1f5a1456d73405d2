"""Rerun live view: stroke, pitch (commanded and measured), forces, currents and power, batched with send_columns."""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from bench.calibration import Calibration, ChannelCal, nominal
from bench.campaign import GaitStep
from bench.device import Received
from protocol.messages import SAMPLE_DTYPE, Samples

FLUSH_SAMPLES = 250  #: samples buffered before one send_columns call (4 per second at 1 kHz)


def has_display(platform: str | None = None, env: Mapping[str, str] | None = None) -> bool:
    """Whether a viewer window can be shown here: Windows and macOS have a desktop unless this is an SSH session
    (without X forwarding); Linux and the other Unixes need an X11 or Wayland display."""
    platform = sys.platform if platform is None else platform
    env = os.environ if env is None else env
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return True
    remote = bool(env.get("SSH_CONNECTION") or env.get("SSH_TTY"))
    if platform.startswith("win") or platform == "cygwin":
        return not remote
    if platform == "darwin":
        return not remote
    return False


def series(samples: np.ndarray, cal: Calibration, tare: tuple[float, float, float] | None = None,
           ) -> dict[str, np.ndarray]:
    """Plot series in units from raw sample rows: entity path -> values."""
    ch: dict[str, ChannelCal] = cal.channels

    def u(name: str) -> np.ndarray:
        return ch[name].to_units(samples[name])

    force = {}
    for axis, name, k in (("thrust", "load_x", 0), ("lift", "load_y", 1), ("side", "load_z", 2)):
        zero = tare[k] if tare else ch[name].offset
        force[axis] = (samples[name].astype(np.float64) - zero) * ch[name].gain
    supply = u("supply")
    i_s, i_p = u("stroke_current"), u("pitch_current")
    return {
        "stroke/commanded": samples["cmd_stroke"] / 100.0, "stroke/measured": u("stroke_pot"),
        "pitch/commanded": samples["cmd_pitch"] / 100.0, "pitch/measured": u("pitch_pot"),
        "force/thrust": force["thrust"], "force/lift": force["lift"], "force/side": force["side"],
        "current/stroke": i_s, "current/pitch": i_p, "power": supply * (i_s + i_p),  # Eq. 2
    }


class LiveView:
    """A runner observer: buffers SAMPLES and sends them to Rerun in columns on the `device_time` timeline."""

    def __init__(self, rr: Any, calibration: Calibration, where: str = "") -> None:
        self.rr, self.cal = rr, calibration
        self.where = where  #: one line: the viewer spawned, or the .rrd path and its expected size
        self._rows: list[np.ndarray] = []
        self._times: list[np.ndarray] = []
        self._n = 0
        self._gait = ""

    @classmethod
    def for_run(cls, out_dir: Path, calibration: Calibration | None = None, app: str = "finbench",
                expected_samples: int | None = None) -> LiveView:
        """Spawn a viewer when there is a display, else save OUT_DIR/live.rrd; `where` says which (and, for the
        .rrd, its expected size from `expected_samples`: bench.estimate)."""
        import rerun as rr

        from bench.estimate import rrd_bytes, size

        rr.init(app)
        if has_display():
            rr.spawn()
            where = "live view: streaming to a Rerun viewer"
        else:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            path = Path(out_dir) / "live.rrd"
            rr.save(str(path))
            expect = f", about {size(rrd_bytes(expected_samples))} for this run" if expected_samples else ""
            where = (f"live view: no display here, so it is saved to {path}{expect}; open it with `rerun {path}` "
                     "(drop --view to save the space)")
        return cls(rr, calibration or nominal(), where)

    def __call__(self, step: GaitStep, r: Received) -> None:
        m = r.message
        if step.gait_id != self._gait:
            self.flush()
            self._gait = step.gait_id
            self.rr.log("gait", self.rr.TextLog(step.gait_id), static=False)
        if isinstance(m, Samples) and len(m.samples):
            self._rows.append(m.samples)
            self._times.append(m.t0_us + np.arange(len(m.samples), dtype=np.int64) * m.period_us)
            self._n += len(m.samples)
            if self._n >= FLUSH_SAMPLES:
                self.flush()

    def flush(self) -> None:
        if not self._rows:
            return
        rows, t_us = np.concatenate(self._rows), np.concatenate(self._times)
        self._rows, self._times, self._n = [], [], 0
        send(self.rr, rows, t_us, self.cal)

    def close(self) -> None:
        self.flush()


def send(rr: Any, rows: np.ndarray, t_us: np.ndarray, cal: Calibration,
         tare: tuple[float, float, float] | None = None) -> None:
    """One send_columns call per plotted series."""
    # whole nanoseconds: float seconds would put 7 ms at 6.999999 ms on the viewer's axis
    t_ns = np.round(np.asarray(t_us, np.float64) * 1e3).astype("timedelta64[ns]")
    times = rr.TimeColumn("device_time", duration=t_ns)
    for path, values in series(rows, cal, tare).items():
        rr.send_columns(path, indexes=[times], columns=rr.Scalars.columns(scalars=values))


def view_recording(path: Path, save: Path | None = None) -> Path | None:
    """`finbench view FILE.mcap`: the recording's samples in units, in a viewer (or an .rrd when headless)."""

    import rerun as rr

    from domain.recording.reader import read_recording

    rec = read_recording(path, validate=True)
    cal = Calibration.from_dict(rec.calibration)
    tare_msgs = rec.messages.get("/fin/tare", [])
    tare = (tare_msgs[-1].offset_x, tare_msgs[-1].offset_y, tare_msgs[-1].offset_z) if tare_msgs else None
    rr.init("finbench-view")
    out = None
    if save is not None or not has_display():
        out = save or path.with_suffix(".rrd")
        rr.save(str(out))
    else:
        rr.spawn()
    rows = rec.sample_rows().astype(SAMPLE_DTYPE)
    period = 1e6 / float(rec.metadata.get("sample_rate_hz", 1000))
    t_us = rec.index.astype(np.float64) * period
    send(rr, rows, t_us, cal, tare)
    for e in rec.messages.get("/fin/events", []):
        rr.set_time("device_time", duration=np.timedelta64(int(e.device_time_us), "us"))
        rr.log("events", rr.TextLog(f"{e.kind} cycle {e.cycle}"))
    rr.disconnect()
    return out
