"""`finbench calibrate`: walk through the reference angles, masses and zero current, fit, write a dated file."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import click
import numpy as np

from bench import calibration as cal
from bench.device import Device, DeviceError

#: the procedure: (channel, unit, reference values the technician sets); masses as the force they exert (N)
PROCEDURE: list[tuple[str, str, list[float]]] = [
    ("stroke_pot", "deg", [-45.0, 0.0, 45.0]),
    ("pitch_pot", "deg", [-45.0, 0.0, 45.0]),
    ("load_x", "N", [0.0, 0.981, 1.962]),
    ("load_y", "N", [0.0, 0.981, 1.962]),
    ("load_z", "N", [0.0, 0.981, 1.962]),
]
G = 9.81
ZERO_CHANNELS = ("stroke_current", "pitch_current")


def mean_counts(device: Device, channel: str, samples: int) -> float:
    """Average `samples` samples of one channel (raw counts) from the device's stream."""
    from protocol.messages import Samples

    values: list[np.ndarray] = []
    got = 0
    while got < samples:
        f = device.next_frame(timeout=device.reply_timeout_s)
        if f is None:
            raise DeviceError("no samples from the device")
        if isinstance(f.message, Samples):
            values.append(f.message.samples[channel].astype(np.float64))
            got += len(f.message.samples)
    return float(np.concatenate(values)[:samples].mean())


@click.command()
@click.option("--device", required=True, help="Device URL (serial port).")
@click.option("--out", "out", type=click.Path(file_okay=False, path_type=Path), default=Path("calibrations"),
              show_default=True, help="Directory for the dated calibration file.")
@click.option("--samples", default=500, show_default=True, help="Samples averaged per reference point.")
def calibrate(device: str, out: Path, samples: int) -> None:
    """Walk through the sensor calibration and write OUT/calibration-<UTC time>.json."""
    from bench.transport import TransportError, open_link

    if device.startswith("sim://"):
        raise click.ClickException("calibrating against sim:// needs the simulated calibration fixture (a protocol "
                                   "message posing the fin / hanging masses), which does not exist yet; use a "
                                   "serial device")
    try:
        session = Device.attach(open_link(device))
        info = session.connect()
    except (TransportError, DeviceError) as exc:
        raise click.ClickException(str(exc)) from None
    channels: dict[str, cal.ChannelCal] = {}
    try:
        for channel, unit, refs in PROCEDURE:
            counts = []
            for ref in refs:
                what = (f"set the {channel.split('_')[0]} to {ref:g} deg" if unit == "deg"
                        else f"hang {ref / G * 1000:.0f} g on the {channel[-1]} axis (0 = nothing)")
                click.prompt(f"{what}, then press Enter", default="", show_default=False)
                counts.append(mean_counts(session, channel, samples))
            channels[channel] = cal.fit_channel(channel, np.array(counts), np.array(refs))
            c = channels[channel]
            click.echo(f"  {channel}: gain {c.gain:.6g} {unit}/count, offset {c.offset:.1f} counts, "
                       f"residual {c.residual_rms:.3g} {unit} rms")
        click.prompt("motors unpowered (zero current), then press Enter", default="", show_default=False)
        for channel in ZERO_CHANNELS:
            unit, _, gain = cal.NOMINAL[channel]
            channels[channel] = cal.ChannelCal(unit, mean_counts(session, channel, samples), gain, 0.0, 1)
            click.echo(f"  {channel}: zero {channels[channel].offset:.1f} counts (nominal gain)")
        unit, zero, gain = cal.NOMINAL["supply"]
        channels["supply"] = cal.ChannelCal(unit, zero, gain)
    finally:
        session.close()
    now = dt.datetime.now(dt.UTC)
    result = cal.Calibration(channels, "", now.isoformat(), info.device_id, {"samples_per_point": samples})
    path = cal.save(result, out, now)
    click.echo(f"wrote {path}; set calibration.file = \"{path}\" in the campaign")
