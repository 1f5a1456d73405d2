"""How long a campaign keeps the tank busy (pure): device seconds per gait from the campaign's own settings.

The model (docs/campaign.md, "Time estimates"), per gait that runs (policy `skip` gaits take none):

    rest_s                                   recorded at rest before the gait
  + tare_samples / sample_rate_hz            when a tare is due (tare.policy)
  + (cycles + 2 * RAMP_CYCLES) / frequency   the cycles and the firmware's ramp-in and ramp-out (half a cycle each)
  + settle_s                                 recorded after GAIT_DONE
  + k * block_samples / sample_rate_hz       the command round trips (TARE, SET_GAIT, START, STOP, GET_STATUS),
                                             counted in SAMPLES blocks: k = 19 in lockstep (sim:// at any speed but
                                             1, where fin-sim applies a command only at a heartbeat horizon), k = 1
                                             in real time (a controller on a serial port or CAN, sim:// at speed=1)

The constants were measured on fin-sim (lockstep: 0.38 s per gait at 1 kHz with 20-sample blocks, 0.63 s with
40-sample blocks, 1.95 s at 200 Hz with 20-sample blocks; real time, speed=1: 0.02 s and 0.1 s) and the model is
checked against the committed sample campaigns' journals (tests/bench/test_estimate.py: within 5 %). Retries,
reconnects and the operator's pauses are not in it: it is the tank time of a campaign that goes right.
"""

from __future__ import annotations

from dataclasses import dataclass

from bench.campaign import Campaign, GaitStep, tare_due
from bench.transport.url import DeviceUrl

RAMP_CYCLES = 0.5  #: ramp-in and ramp-out, each (firmware/core/fin_gait.h FIN_GAIT_DEFAULT_RAMP_CYCLES)
LOCKSTEP_BLOCKS = 19  #: SAMPLES blocks of device time the command round trips of one gait take in lockstep
REALTIME_BLOCKS = 1  #: ... in real time
#: bytes the live view's .rrd grows per sample (11 series on one timeline; measured with `run --view`: 223)
RRD_BYTES_PER_SAMPLE = 225


@dataclass(frozen=True)
class Estimate:
    """A campaign's expected device time, in parts (seconds), for the gaits that run."""

    gaits: int
    rest_s: float
    tare_s: float
    cycles_s: float  #: the cycles and the ramps
    settle_s: float
    commands_s: float
    samples: int  #: samples the recordings will hold (device time x sample rate)

    @property
    def device_s(self) -> float:
        return self.rest_s + self.tare_s + self.cycles_s + self.settle_s + self.commands_s

    def line(self) -> str:
        """One line: the total and its parts."""
        return (f"estimated tank time {duration(self.device_s)} for {self.gaits} gaits ({self.device_s:.0f} s of "
                f"device time: cycles and ramps {self.cycles_s:.0f} s, rest {self.rest_s:.0f} s, tare "
                f"{self.tare_s:.0f} s, settle {self.settle_s:.0f} s, command round trips {self.commands_s:.0f} s; "
                "retries not included)")


def lockstep(url: DeviceUrl | str | None) -> bool:
    """Whether a device URL runs in lockstep (sim:// at any speed but 1); None: unknown, taken as real time."""
    if url is None:
        return False
    url = DeviceUrl.parse(url)
    return url.scheme == "sim" and url.option("speed", "max") not in ("1", "1.0")


def estimate(c: Campaign, steps: list[GaitStep], device: DeviceUrl | str | None = None) -> Estimate:
    """The device time of `steps` (the campaign's planned order; skipped gaits take none) against `device`."""
    block_s = c.block_samples / c.sample_rate_hz
    k = LOCKSTEP_BLOCKS if lockstep(device if device is not None else c.device) else REALTIME_BLOCKS
    run = [s for s in steps if s.action != "skip"]
    tares = sum(tare_due(c, i) for i in range(len(run)))
    cycles_s = sum((c.cycles + 2 * RAMP_CYCLES) / s.gait.frequency_hz for s in run)
    parts = {"rest_s": c.rest_s * len(run), "tare_s": tares * c.tare_samples / c.sample_rate_hz,
             "cycles_s": cycles_s, "settle_s": c.settle_s * len(run), "commands_s": k * block_s * len(run)}
    total = sum(parts.values())
    return Estimate(len(run), samples=int(round(total * c.sample_rate_hz)), **parts)


def duration(seconds: float) -> str:
    """3.1 h as '3 h 06 min', 95 s as '1 min 35 s', 12.3 s as '12.3 s'."""
    if seconds >= 3600:
        h, rest = divmod(int(round(seconds / 60)), 60)
        return f"{h} h {rest:02d} min"
    if seconds >= 60:
        m, s = divmod(int(round(seconds)), 60)
        return f"{m} min {s:02d} s"
    return f"{seconds:.1f} s"


def rrd_bytes(samples: int) -> int:
    """The expected size of the live view's .rrd for `samples` samples."""
    return samples * RRD_BYTES_PER_SAMPLE


def size(n_bytes: float) -> str:
    """Bytes for people: '45 MB', '820 kB'."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.0f} {unit}" if n_bytes >= 10 * scale else f"{n_bytes / scale:.1f} {unit}"
    return f"{n_bytes:.0f} B"
