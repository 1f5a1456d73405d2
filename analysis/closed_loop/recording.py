"""The MCAP recording of a closed loop on a device: every byte of the link, its frames, the gait of every cycle.

One file, OUT/device.mcap, written as the campaign recorder writes a gait (domain.recording.writer: a hidden
partial name, small chunks, fsync, rename when finished), so `finbench view`, `status` and `replay` read it, and
`finbench closed-loop --device replay://OUT/device.mcap` flies the same run again against the recording (the same
models, mission and seed choose the same gaits, and the mock answers each SET_GAIT as the device did).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from analysis.closed_loop.device_plant import DevicePlant
from analysis.closed_loop.loop import CycleRecord
from bench.device import Received
from domain.gait import Gait
from domain.recording.writer import Finished, GaitRecorder, session_metadata

RECORDING_ID = "device"  #: OUT/device.mcap


class LoopRecorder:
    """Records a DevicePlant's link from now on (tap and frame hook); `cycle` adds each loop cycle's gait."""

    def __init__(self, out_dir: str | Path, plant: DevicePlant, device_url: str, spec: dict[str, Any]) -> None:
        info = plant.device.info
        metadata = {"kind": "closed-loop", "gait_id": RECORDING_ID, "closed_loop": spec,
                    **session_metadata(info, device_url, plant.calibration),
                    "sample_rate_hz": str(info.sample_rate_hz) if info else ""}
        self.recorder = GaitRecorder(out_dir, RECORDING_ID, metadata, log_time_ns=time.time_ns())
        self.plant = plant
        plant.device.tap = self.recorder.raw
        plant.on_frame = self._frame

    def _frame(self, r: Received) -> None:
        self.recorder.frame(r.message, time.time_ns())

    def cycle(self, r: CycleRecord) -> None:
        """Loop cycle r.cycle: the gait the selector chose (on /fin/gait, as a campaign records its gaits) and the
        decision's predicted 90 % interval beside the measured cycle means (on /loop/cycle)."""
        g = Gait(r.frequency_hz, r.stroke_amplitude_deg, r.pitch_amplitude_deg, r.stroke_pitch_offset_deg,
                 r.direction)
        now = time.time_ns()
        self.recorder.gait({"index": r.cycle, "gait_id": f"cycle-{r.cycle:05d}", "gait": g.to_dict(),
                            "requested": g.to_dict(), "attainable": g.attainable, "policy": "closed-loop",
                            "action": "selected"}, 1, now)
        self.recorder.loop_cycle(r.as_dict(), now)

    def finish(self) -> Finished:
        """Stop recording and publish the file (also after a device fault: what was recorded is kept)."""
        self.plant.device.tap = None
        self.plant.on_frame = None
        return self.recorder.finish()
