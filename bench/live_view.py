"""Rerun views (`run --view`, `finbench view`): series in units, batched with send_columns, and a blueprint.

The blueprint (rerun.blueprint) lays out one panel per quantity: stroke and pitch, each with commanded and measured
overlaid (deg), the three forces (N), both motor currents (A), electrical power (W, Eq. 2) and the device events
(a text log, and markers on the stroke panel). Entity paths end their first part with the unit (`/stroke_deg/
measured`), and each series is named with its unit, so every plot says what it shows. docs/viewing.md.
"""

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
from protocol.messages import SAMPLE_DTYPE, Event, EventKind, Samples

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
        "stroke_deg/commanded": samples["cmd_stroke"] / 100.0, "stroke_deg/measured": u("stroke_pot"),
        "pitch_deg/commanded": samples["cmd_pitch"] / 100.0, "pitch_deg/measured": u("pitch_pot"),
        "force_n/thrust": force["thrust"], "force_n/lift": force["lift"], "force_n/side": force["side"],
        "current_a/stroke": i_s, "current_a/pitch": i_p, "power_w/electrical": supply * (i_s + i_p),  # Eq. 2
    }


#: panel title -> (origin entity, its unit): one TimeSeriesView each (the entities below the origin overlaid)
PANELS = {
    "Stroke (deg): commanded and measured": ("/stroke_deg", "deg"),
    "Pitch (deg): commanded and measured": ("/pitch_deg", "deg"),
    "Forces (N): thrust, lift, side": ("/force_n", "N"),
    "Motor currents (A)": ("/current_a", "A"),
    "Electrical power (W)": ("/power_w", "W"),
}
EVENTS = "/events"  #: the device events as a text log (and as markers at /stroke_deg/events)
GAITS = "/gait"  #: one text line per gait, where it starts


def label(path: str) -> str:
    """The legend name of a series: 'stroke measured (deg)'."""
    head, _, tail = path.strip("/").partition("/")
    quantity, _, unit = head.rpartition("_")
    return f"{quantity} {tail} ({dict(deg='deg', n='N', a='A', w='W').get(unit, unit)})"


def blueprint() -> Any:
    """The layout: stroke and pitch side by side, forces, currents beside power, then the events."""
    import rerun.blueprint as rrb

    views = {name: rrb.TimeSeriesView(origin=origin, name=name) for name, (origin, _) in PANELS.items()}
    names = list(PANELS)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(views[names[0]], views[names[1]]),
            views[names[2]],
            rrb.Horizontal(views[names[3]], views[names[4]]),
            rrb.TextLogView(origin="/", contents=[EVENTS, GAITS], name="Events and gaits"),
            row_shares=[3, 3, 3, 1],
        ),
        collapse_panels=True,
    )


def log_labels(rr: Any) -> None:
    """Each series' legend name with its unit (static), and the event markers' style."""
    probe = series(np.zeros(1, SAMPLE_DTYPE), nominal())
    for path in probe:
        rr.log(path, rr.SeriesLines(names=label(path)), static=True)
    rr.log("stroke_deg/events", rr.SeriesPoints(names="device event (deg)", markers="diamond", marker_sizes=6.0),
           static=True)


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
            rr.send_blueprint(blueprint())
            where = "live view: streaming to a Rerun viewer"
        else:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            path = Path(out_dir) / "live.rrd"
            rr.save(str(path), default_blueprint=blueprint())
            expect = f", about {size(rrd_bytes(expected_samples))} for this run" if expected_samples else ""
            where = (f"live view: no display here, so it is saved to {path}{expect}; open it with `rerun {path}` "
                     "(drop --view to save the space)")
        log_labels(rr)
        return cls(rr, calibration or nominal(), where)

    def __call__(self, step: GaitStep, r: Received) -> None:
        m = r.message
        if step.gait_id != self._gait:
            self.flush()
            self._gait = step.gait_id
            self.rr.log("gait", self.rr.TextLog(step.gait_id), static=False)
        if isinstance(m, Event):
            self.flush()
            self.rr.set_time("device_time", duration=np.timedelta64(int(m.device_time_us), "us"))
            self.rr.log("events", self.rr.TextLog(f"{_kind(m.kind)} cycle {m.cycle}"))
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
         tare: tuple[float, float, float] | None = None, wall: Any = None) -> None:
    """One send_columns call per plotted series, on `device_time` (and `time`, wall clock, with a Timeline)."""
    # whole nanoseconds: float seconds would put 7 ms at 6.999999 ms on the viewer's axis
    t_ns = np.round(np.asarray(t_us, np.float64) * 1e3).astype("timedelta64[ns]")
    times = [rr.TimeColumn("device_time", duration=t_ns)]
    if wall is not None:
        stamps = wall.wall_anchor_ns + (np.asarray(t_us, np.float64) - wall.device_anchor_us) * 1e3
        times.append(rr.TimeColumn("time", timestamp=np.round(stamps).astype("int64").astype("datetime64[ns]")))
    for path, values in series(rows, cal, tare).items():
        rr.send_columns(path, indexes=times, columns=rr.Scalars.columns(scalars=values))


def _kind(kind: int) -> str:
    try:
        return EventKind(kind).name
    except ValueError:
        return f"UNKNOWN_{int(kind)}"


def view_recording(path: Path, save: Path | None = None) -> Path | None:
    """`finbench view FILE.mcap`: the recording's samples in units, in a viewer (or an .rrd when headless)."""
    return view_recordings([path], save or None, path.with_suffix(".rrd"))


def view_recordings(paths: list[Path], save: Path | None, default_rrd: Path,
                    skipped: list[str] | None = None) -> Path | None:
    """`finbench view FILE.mcap | CAMPAIGN_DIR`: every recording on one timeline (format 2: `time`, the session's
    wall clock; `device_time` always), each gait's start a line of the /gait log, with the blueprint.

    With `skipped` (a campaign directory's view), a damaged recording is skipped and its one-line reason appended
    there (issue 20: the rest is shown); without it, or when every recording is damaged, RecordingError ends it."""
    import rerun as rr

    from domain.recording.merge import is_merged, read_merged
    from domain.recording.reader import RecordingError, read_recording

    rr.init("finbench-view")
    out = tmp = None
    if save is not None or not has_display():
        out = save or default_rrd
        tmp = out.with_name(f".{out.name}.{os.getpid()}.partial")  # issue 20: a damaged recording leaves no .rrd
        try:
            rr.save(str(tmp), default_blueprint=blueprint())
        except RuntimeError as exc:  # rerun's "Failed to create file: Read-only file system ..."
            raise OSError(f"cannot write {out}: {str(exc).split(',')[0]}; give --save a path in a writable folder"
                          ) from None
    else:
        rr.spawn()
        rr.send_blueprint(blueprint())
    try:
        log_labels(rr)
        shown = 0
        for path in paths:
            try:
                recs = read_merged(path) if is_merged(path) else [read_recording(path, validate=True)]
            except RecordingError as exc:
                if skipped is None or (shown == 0 and path == paths[-1]):
                    raise
                skipped.append(str(exc).splitlines()[0])
                continue
            for rec in recs:
                _send_recording(rr, rec)
            shown += 1
    finally:
        rr.disconnect()
        if tmp is not None and sys.exc_info()[0] is not None:
            tmp.unlink(missing_ok=True)
    if tmp is not None and out is not None:
        os.replace(tmp, out)
    return out


def _send_recording(rr: Any, rec: Any) -> None:
    cal = Calibration.from_dict(rec.calibration)
    tare_msgs = rec.messages.get("/fin/tare", [])
    tare = (tare_msgs[-1].offset_x, tare_msgs[-1].offset_y, tare_msgs[-1].offset_z) if tare_msgs else None
    rows = rec.sample_rows().astype(SAMPLE_DTYPE)
    if not len(rows):
        return
    t_us = rec.t_us
    wall = rec.timeline

    def at(device_us: float) -> None:
        rr.set_time("device_time", duration=np.timedelta64(int(device_us), "us"))
        if wall is not None:
            rr.set_time("time", timestamp=np.datetime64(wall.log_time_ns(device_us), "ns"))

    at(float(t_us[0]))
    rr.log("gait", rr.TextLog(f"{rec.metadata.get('gait_id', rec.path.stem)} ({rec.path.name})"))
    send(rr, rows, t_us, cal, tare, wall)
    measured = series(rows, cal, tare)["stroke_deg/measured"]
    for e in rec.messages.get("/fin/events", []):
        at(float(e.device_time_us))
        rr.log("events", rr.TextLog(f"{e.kind} cycle {e.cycle}"))
        k = int(np.clip(np.searchsorted(t_us, e.device_time_us), 0, len(t_us) - 1))
        rr.log("stroke_deg/events", rr.Scalars(float(measured[k])))
