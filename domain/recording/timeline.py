"""The recording timeline: every message's MCAP log_time is its device time on a wall clock fixed at session start.

    log_time_ns = wall_anchor_ns + (device_time_us - device_anchor_us) * 1000

The pair (wall_anchor_ns, device_anchor_us) is taken once, when the session starts (the runner: at connect, from the
device's STATUS), and stored in every recording's metadata (`timeline`), so a lockstep run (speed=max) spans its
simulated duration and consecutive gaits of one session follow each other without a gap or an overlap. The host's
own receive time of each message is kept beside it as the message's MCAP publish_time (docs/architecture.md,
"Recording format", says why there).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

#: the mapping's rule, stored beside the anchors so a reader outside finbench can apply it
RULE = "log_time_ns = wall_anchor_ns + (device_time_us - device_anchor_us) * 1000"


@dataclass(frozen=True)
class Timeline:
    """Device time (us since boot) mapped to the host's wall clock (ns since the Unix epoch)."""

    wall_anchor_ns: int
    device_anchor_us: int

    def log_time_ns(self, device_time_us: float) -> int:
        """The log time of a device time (never negative)."""
        return max(0, self.wall_anchor_ns + round((device_time_us - self.device_anchor_us) * 1000))

    def device_time_us(self, log_time_ns: int) -> float:
        """The device time of a log time (the inverse of log_time_ns)."""
        return self.device_anchor_us + (log_time_ns - self.wall_anchor_ns) / 1000

    def to_dict(self) -> dict[str, Any]:
        """The metadata form (JSON in a recording's `timeline` key)."""
        return {"wall_anchor_ns": self.wall_anchor_ns, "device_anchor_us": self.device_anchor_us, "rule": RULE}

    @classmethod
    def from_metadata(cls, metadata: dict[str, str]) -> Timeline | None:
        """The timeline of a recording's metadata; None for a format-1 file (log_time was the host read time)."""
        text = metadata.get("timeline")
        if not text:
            return None
        doc = json.loads(text)
        return cls(int(doc["wall_anchor_ns"]), int(doc["device_anchor_us"]))


def at_connect(device_time_us: int, wall_ns: int, previous: Timeline | None = None, previous_end_ns: int = 0
               ) -> Timeline:
    """The timeline of a session that starts now: the previous one while the device clock ran on (a reconnect to the
    same running device), else a new anchor, placed after everything already recorded (a rebooted device or a fresh
    simulator restarts its clock; at speed=max the wall clock lags the device clock)."""
    if previous is not None and device_time_us >= previous.device_anchor_us \
            and previous.log_time_ns(device_time_us) >= previous_end_ns:
        return previous
    return Timeline(max(wall_ns, previous_end_ns + 1), int(device_time_us))
