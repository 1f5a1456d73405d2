"""`finbench calibrate`: the reference points (sim: set by SIM_FIXTURE; else by the technician), fit, dated file.

The device is driven through bench.session (connect with CONFIGURE of every channel, the fault watch on every frame
taken: an ESTOP during the walk-through ends it with one line)."""

from __future__ import annotations

import datetime as dt
from collections.abc import Callable
from pathlib import Path

import click
import numpy as np

from bench import calibration as cal
from bench.device import DeviceError, NackError
from bench.session import Session
from protocol.messages import FixtureKind, Samples, SimFixture

SETTLE_SAMPLES = 50  #: samples skipped after a point is set (and the block that was being filled then)
Setter = Callable[[cal.Point], None]


def mean_counts(session: Session, samples: int, skip: int = SETTLE_SAMPLES) -> dict[str, float]:
    """Mean raw counts of every channel over `samples` samples taken after the point was set: frames read before
    are dropped, then the first block (it may have begun earlier) and `skip` samples more."""
    session.drain()
    rows: list[np.ndarray] = []
    got, first = 0, True
    while got < samples:
        r = session.next(timeout=session.device.reply_timeout_s)
        if r is None:
            raise DeviceError("no samples from the device; is it streaming?")
        f = r.frame
        if not isinstance(f.message, Samples) or first:
            first = first and not isinstance(f.message, Samples)
            continue
        block = f.message.samples[min(skip, len(f.message.samples)):]
        skip = max(0, skip - len(f.message.samples))
        rows.append(block)
        got += len(block)
    data = np.concatenate(rows)[:samples]
    return {name: float(data[name].astype(np.float64).mean()) for name in data.dtype.names or ()}


def fixture_setter(session: Session) -> Setter | None:
    """SIM_FIXTURE answers the prompts when the device has the simulated fixture; None when it NACKs it (a real
    controller: UNKNOWN_COMMAND)."""
    try:
        session.command(SimFixture(kind=FixtureKind.RELEASE))
    except NackError as exc:
        if exc.reason == "UNKNOWN_COMMAND":
            return None
        raise

    def pose(stroke: float, pitch: float) -> None:
        session.command(SimFixture(kind=FixtureKind.POSE, stroke_deg=stroke, pitch_deg=pitch, motors_off=1))

    def set_point(pt: cal.Point) -> None:
        if pt.approach:  # to the point from the side the sweep comes from, held there a moment first
            before = pt.reference - pt.approach * cal.APPROACH_DEG
            for angle in (before, pt.reference):
                pose(*((angle, 0.0) if pt.channel == "stroke_pot" else (0.0, angle)))
                if angle == before:
                    mean_counts(session, SETTLE_SAMPLES, skip=0)
        elif pt.channel == "current":
            pose(0.0, 0.0)  # held, bridges unpowered
            session.command(SimFixture(kind=FixtureKind.MASS, motors_off=1))
        else:
            pose(0.0, 0.0)
            force = {f"force_{pt.channel[-1]}_n": pt.reference}
            session.command(SimFixture(kind=FixtureKind.MASS, motors_off=1, **force))

    return set_point


def technician_setter(pt: cal.Point) -> None:
    """Asks the technician to set the point and waits for Enter."""
    click.prompt(f"{pt.instruction()}, then press Enter", default="", show_default=False)


def run_procedure(session: Session, set_point: Setter, samples: int) -> list[dict[str, float]]:
    """Sets each point of the procedure and measures the mean counts there."""
    counts = []
    for pt in cal.procedure():
        set_point(pt)
        counts.append(mean_counts(session, samples))
    return counts


def report(result: cal.Calibration) -> None:
    """Gain, offset and rms residual per fitted channel."""
    for name, c in result.channels.items():
        if c.points > 1:
            click.echo(f"  {name}: gain {c.gain:.6g} {c.unit}/count, offset {c.offset:.1f} counts, "
                       f"residual {c.residual_rms:.3g} {c.unit} rms over {c.points} points")
        elif c.points == 1:
            click.echo(f"  {name}: zero {c.offset:.1f} counts (nominal gain)")


@click.command()
@click.option("--device", required=True, help="Device URL (serial port, or sim://MATERIAL with its fixture).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("calibrations"),
              show_default=True, help="Directory for the dated calibration file.")
@click.option("--samples", default=500, show_default=True, type=click.IntRange(10, 100000),
              help="Samples averaged per reference point.")
def calibrate(device: str, out: Path, samples: int) -> None:
    """Walk through the sensor calibration and write OUT/calibration-<UTC time>.json."""
    from bench.transport import TransportError

    try:
        session = Session.open(device)
    except TransportError as exc:
        raise click.ClickException(str(exc)) from None
    except DeviceError as exc:
        raise click.ClickException(f"{device}: {exc}") from None
    try:
        info = session.info
        assert info is not None
        set_point = fixture_setter(session)
        if set_point is not None:
            click.echo(f"{info.device_id}: the simulated fixture sets every reference point")
        counts = run_procedure(session, set_point or technician_setter, samples)
        if set_point is not None:
            session.command(SimFixture(kind=FixtureKind.RELEASE))
    except (DeviceError, TransportError) as exc:
        raise click.ClickException(f"{device}: {exc}") from None
    finally:
        session.close()
    now = dt.datetime.now(dt.UTC)
    notes = {"samples_per_point": samples, "fixture": "simulated" if set_point is not None else "technician"}
    try:
        result = cal.fit_points(cal.procedure(), counts, notes, now.isoformat(), info.device_id)
    except cal.CalibrationError as exc:
        raise click.ClickException(str(exc)) from None
    report(result)
    path = cal.save(result, out, now)
    click.echo(f"wrote {path}; set calibration.file = \"{path}\" in the campaign")
