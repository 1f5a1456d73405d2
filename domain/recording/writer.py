"""The recording writer: one gait (or one closed loop) per MCAP file, protobuf channels, metadata, attachments;
written to a partial name, fsynced, renamed."""

from __future__ import annotations

import json
import os
import socket
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from mcap.writer import CompressionType
from mcap_protobuf.schema import register_schema

from domain import __version__
from domain.checksum import sha256_of
from domain.gait import Gait
from domain.recording import FORMAT_VERSION, METADATA_NAME, calibrated, can_frames, schemas
from domain.recording.fast_write import FastWriter
from domain.recording.timeline import Timeline
from protocol.messages import PROTOCOL_MAJOR, PROTOCOL_MINOR, SAMPLE_DTYPE, EventKind, FaultFlag, State

CHUNK_SIZE = 64 * 1024  #: small chunks bound what a crash can lose (DESIGN.md section 5)


def session_metadata(info: Any, device_url: str, calibration: dict[str, Any]) -> dict[str, Any]:
    """What every recording says of its session: protocol, device (its INFO, None if none came), calibration,
    software, host and start time. Callers add what they recorded (the gait, a closed loop's settings)."""
    return {
        "recording_format": str(FORMAT_VERSION), "protocol_version": f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}",
        "firmware_build_id": info.firmware_build_id if info else "", "device_id": info.device_id if info else "",
        "device_info": info.to_dict() if info else {}, "device_url": device_url, "calibration": calibration,
        "software_version": __version__, "host": socket.gethostname(),
        "start_time": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def final_name(gait_id: str) -> str:
    """The file name of a complete recording."""
    return f"{gait_id}.mcap"


def partial_name(gait_id: str) -> str:
    """The file name a recording has while being written (hidden, never mistaken for a complete one)."""
    return f".{gait_id}.mcap.partial"


@dataclass(frozen=True)
class Finished:
    """A recording that was completed: its final path, checksum and size."""

    path: Path
    sha256: str
    size: int


class GaitRecorder:
    """Writes one gait's recording. Use `finish()` to publish it, `abort()` to throw the partial file away.

    Every message's log_time is its device time on the recording's timeline (domain.recording.timeline); the `host_ns`
    each method takes is the host's wall clock when the message came in (or was made), stored as its publish_time.
    A message without a device time of its own (gait, tare, truth, link stats, raw bytes, a closed loop's cycle) is
    placed at the newest device time seen; those before the first device time are held back and written
    at it, so a file's log-time span is the device time it covers.
    """

    def __init__(self, directory: str | Path, gait_id: str, metadata: dict[str, Any],
                 attachments: dict[str, tuple[str, bytes]] | None = None, log_time_ns: int = 0,
                 compression: CompressionType = CompressionType.ZSTD, chunk_size: int = CHUNK_SIZE, *,
                 timeline: Timeline | None = None, calibrated_hz: float = calibrated.CALIBRATED_HZ) -> None:
        """Open `DIR/.GAIT_ID.mcap.partial`; metadata values that are not strings are stored as JSON.

        `attachments` maps a name to (media type, bytes), e.g. {"campaign.toml": ("application/toml", text)}.
        `timeline`: the session's (its anchors go in the metadata); None: anchored at the first device time seen, on
        the host clock of that moment (the metadata is then written at that moment). `calibrated_hz`: the rate of
        /fin/calibrated (0: none). `log_time_ns`: the attachments' time (default: the timeline's wall anchor).
        """
        self.directory = Path(directory)
        self.gait_id = gait_id
        self.partial = self.directory / partial_name(gait_id)
        self.final = self.directory / final_name(gait_id)
        self._fh = open(self.partial, "wb")  # noqa: SIM115 - closed in finish/abort
        # data-section CRC on too (the reader checks it with the chunk and summary CRCs: any changed byte is noticed)
        self._w = FastWriter(self._fh, chunk_size=chunk_size, compression=compression, enable_data_crcs=True)
        self._w.start(profile="", library="finbench")
        self._channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, name in schemas.TOPICS.items():
            if name not in schema_ids:
                schema_ids[name] = register_schema(self._w, schemas.CLASSES[name])
            self._channels[topic] = self._w.register_channel(topic, "protobuf", schema_ids[name])
        self._raw_offset = {"/raw/tx": 0, "/raw/rx": 0}
        self._seq: dict[str, int] = dict.fromkeys([*schemas.TOPICS, can_frames.TOPIC], 0)
        self._metadata = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in metadata.items()}
        self._calibration = _as_dict(metadata.get("calibration", {}))
        self._timeline = timeline
        self._device_now_us: float | None = None  #: the newest device time seen (None: none yet)
        self._pending: list[tuple[str, Any, int]] = []  #: (topic, message, host ns) held back until a device time
        self._clock: tuple[list[int], list[float]] = ([], [])  #: (host ns, device us) of each SAMPLES block
        self._calibrated_hz = calibrated_hz
        self._every, self._period_us = 0, 0.0  #: the newest block's decimation and sample period
        self._kept: list[bytes] = []  #: the kept samples (SAMPLE_DTYPE rows as bytes) with their index and time
        self._kept_index: list[int] = []
        self._kept_us: list[float] = []
        self._tare: dict[str, Any] | None = None
        if timeline is not None:
            self._write_metadata()
        at = log_time_ns or (timeline.wall_anchor_ns if timeline is not None else time.time_ns())
        for name, (media_type, data) in (attachments or {}).items():
            self._w.add_attachment(at, at, name, media_type, data)
        self.samples_received = 0
        self._closed = False

    # ------------------------------------------------------------------ the timeline

    def _write_metadata(self) -> None:
        assert self._timeline is not None
        self._w.add_metadata(METADATA_NAME, {**self._metadata, "timeline": json.dumps(self._timeline.to_dict())})

    def _seen(self, device_us: float, host_ns: int) -> None:
        """A device time came in: anchor the timeline on the first, then write what was held back at it."""
        if self._device_now_us is None:
            if self._timeline is None:
                self._timeline = Timeline(int(host_ns) or time.time_ns(), int(device_us))
                self._write_metadata()
            self._device_now_us = device_us
            pending, self._pending = self._pending, []
            for topic, message, host in pending:
                self._write(topic, message, device_us, host)
        elif device_us > self._device_now_us:
            self._device_now_us = device_us

    @property
    def timeline(self) -> Timeline | None:
        """The recording's timeline (None while a lazily anchored one has seen no device time)."""
        return self._timeline

    @property
    def log_end_ns(self) -> int:
        """The log time of the newest device time seen (0: none yet)."""
        if self._timeline is None or self._device_now_us is None:
            return 0
        return self._timeline.log_time_ns(self._device_now_us)

    # ------------------------------------------------------------------ channels

    def _write(self, topic: str, message: Any, device_us: float, host_ns: int) -> None:
        assert self._timeline is not None
        self._seq[topic] += 1
        t = self._timeline.log_time_ns(device_us)
        self._w.add_message(self._channels[topic], t, message.SerializeToString(), max(0, int(host_ns)) or t,
                            self._seq[topic])

    def _put(self, topic: str, message: Any, host_ns: int, device_us: float | None = None) -> None:
        """Write at `device_us` (default: the newest device time; held back before the first), host time as
        publish_time."""
        if device_us is not None:
            self._seen(device_us, host_ns)
        if self._device_now_us is None:
            self._pending.append((topic, message, host_ns))
            return
        self._write(topic, message, self._device_now_us if device_us is None else device_us, host_ns)

    def can_frame(self, frame: Any, host_ns: int) -> None:
        """One raw CAN frame seen on the bus (a domain.recording.can_frames.CapturedFrame), for can-export.

        The /can/frames channel is registered on the first frame, so serial recordings do not carry it. Frames are
        written after the gait (the runner drains its capture): each is placed at the device time its host time
        falls at between the SAMPLES blocks' receive times.
        """
        if can_frames.TOPIC not in self._channels:
            self._channels[can_frames.TOPIC] = can_frames.register(self._w)
        self._seq[can_frames.TOPIC] += 1
        hosts, devices = self._clock
        if self._timeline is None or not hosts:
            t = int(host_ns)
        else:
            t = self._timeline.log_time_ns(float(np.interp(host_ns, hosts, devices)))
        self._w.add_message(self._channels[can_frames.TOPIC], t, can_frames.encode(frame), int(host_ns) or t,
                            self._seq[can_frames.TOPIC])

    def loop_cycle(self, values: dict[str, Any], host_ns: int) -> None:
        """A closed loop's cycle (schemas.MESSAGES["LoopCycle"] fields: the decision's predicted interval beside
        the measured cycle means); /loop/cycle is registered on the first one."""
        topic = "/loop/cycle"
        if topic not in self._channels:
            cls = schemas.CLASSES[schemas.LAZY_TOPICS[topic]]
            self._channels[topic] = self._w.register_channel(topic, "protobuf", register_schema(self._w, cls))
            self._seq[topic] = 0
        names = [name for name, _, _ in schemas.MESSAGES["LoopCycle"]]
        self._put(topic, schemas.LoopCycle(**{k: values[k] for k in names}), host_ns)

    def raw(self, direction: str, data: bytes, host_ns: int) -> None:
        """Bytes as written to (`tx`) or read from (`rx`) the device, in the chunks they moved in."""
        topic = f"/raw/{direction}"
        self._put(topic, schemas.RawBytes(offset=self._raw_offset[topic], data=data), host_ns)
        self._raw_offset[topic] += len(data)

    def samples(self, msg: Any, host_ns: int) -> None:
        """A SAMPLES frame as one SampleBlock (packed repeated field per sample field), at its first sample's time."""
        items = msg.samples
        block = schemas.SampleBlock(first_index=msg.first_index, t0_us=msg.t0_us, period_us=msg.period_us,
                                    count=len(items), **{n: items[n].tolist() for n in SAMPLE_DTYPE.names})
        self._put("/fin/samples", block, host_ns, msg.t0_us)
        n = len(items)
        if n:
            last_us = msg.t0_us + (n - 1) * msg.period_us
            self._seen(last_us, host_ns)
            self._clock[0].append(int(host_ns))
            self._clock[1].append(float(last_us))
            self._keep(msg)
        self.samples_received += n

    def _keep(self, msg: Any) -> None:
        """Keep the samples /fin/calibrated will carry: index divisible by N, N from the block's own sample period
        (a block sent before CONFIGURE took effect runs at the device's default rate)."""
        every = calibrated.every_nth(msg.period_us, self._calibrated_hz)
        if not every:
            return
        self._every, self._period_us = every, float(msg.period_us)
        first = (-msg.first_index) % every  # the block's first sample whose index is divisible by `every`
        if first < len(msg.samples):  # a strided slice: no boolean mask over a structured array (the costly part)
            self._kept.append(msg.samples[first::every].tobytes())  # bytes: concatenating structured arrays is slow
            period = float(msg.period_us)
            for offset in range(first, len(msg.samples), every):  # one or two per block: plain ints and floats
                self._kept_index.append(msg.first_index + offset)
                self._kept_us.append(msg.t0_us + offset * period)

    def event(self, msg: Any, host_ns: int) -> None:
        kind = _name(EventKind, msg.kind)
        self._put("/fin/events", schemas.Event(kind=kind, kind_id=int(msg.kind), device_time_us=msg.device_time_us,
                                               cycle=msg.cycle, sample_index=msg.sample_index),
                  host_ns, msg.device_time_us)

    def status(self, msg: Any, host_ns: int) -> None:
        self._put("/fin/status", schemas.Status(state=_name(State, msg.state), state_id=int(msg.state),
                                                fault_flags=int(msg.fault_flags), faults=fault_names(msg.fault_flags),
                                                device_time_us=msg.device_time_us,
                                                samples_dropped=msg.samples_dropped),
                  host_ns, msg.device_time_us)

    def tare(self, msg: Any, host_ns: int) -> None:
        tare = schemas.Tare(offset_x=msg.offset_x, offset_y=msg.offset_y, offset_z=msg.offset_z, samples=msg.samples)
        self._tare = {f.name: getattr(tare, f.name) for f in tare.DESCRIPTOR.fields}  # float32, as the reader has it
        self._put("/fin/tare", tare, host_ns)

    def truth(self, msg: Any, host_ns: int) -> None:
        fields = {name: getattr(msg, name) for name, _, _ in schemas.MESSAGES["Truth"]}
        self._put("/fin/truth", schemas.Truth(**fields), host_ns)

    def gait(self, step: dict[str, Any], cycles: int, host_ns: int) -> None:
        """The commanded gait and its attainable-region decision: a campaign step's JSON form (GaitStep.to_dict())."""
        requested = Gait.from_dict(step["requested"])
        self._put("/fin/gait", schemas.Gait(
            index=step["index"], gait_id=step["gait_id"], **Gait.from_dict(step["gait"]).to_dict(), cycles=cycles,
            attainable=step["attainable"], policy=step["policy"], action=step["action"],
            requested_stroke_amplitude_deg=requested.stroke_amplitude_deg,
            requested_pitch_amplitude_deg=requested.pitch_amplitude_deg), host_ns)

    def link_stats(self, stats: dict[str, int], host_ns: int) -> None:
        """Decoder error counts and sample accounting (keys: the LinkStats fields; missing ones are 0)."""
        names = [name for name, _, _ in schemas.MESSAGES["LinkStats"]]
        self._put("/fin/link", schemas.LinkStats(**{k: int(stats.get(k, 0)) for k in names}), host_ns)

    DISPATCH = {"SAMPLES": "samples", "EVENT": "event", "STATUS": "status", "TARE_RESULT": "tare",
                "SIM_TRUTH": "truth"}

    def frame(self, msg: Any, host_ns: int) -> None:
        """Record a decoded device message on its channel (ACK/NACK/INFO live in /raw/rx only)."""
        method = self.DISPATCH.get(type(msg).NAME)
        if method is not None:
            getattr(self, method)(msg, host_ns)

    def _write_calibrated(self) -> None:
        """/fin/calibrated from the kept samples, with the gait's tare (written once the tare is known)."""
        if not self._kept or self._timeline is None:
            return
        rows = np.frombuffer(b"".join(self._kept), SAMPLE_DTYPE)
        index = np.array(self._kept_index, np.int64)
        t_us = np.array(self._kept_us, np.float64)
        order = np.argsort(index, kind="stable")
        rows, index, t_us = rows[order], index[order], t_us[order]
        out = calibrated.messages(self._calibration, self._tare, index, t_us, {n: rows[n] for n in SAMPLE_DTYPE.names})
        if out is None:
            return
        cls = schemas.CLASSES[schemas.LAZY_TOPICS[calibrated.TOPIC]]
        channel = self._w.register_channel(calibrated.TOPIC, "protobuf", register_schema(self._w, cls),
                                           calibrated.channel_metadata(self._every, self._period_us))
        for seq, (device_us, data) in enumerate(out, 1):
            t = self._timeline.log_time_ns(device_us)
            self._w.add_message(channel, t, data, t, seq)

    # ------------------------------------------------------------------ completion

    def finish(self) -> Finished:
        """Write /fin/calibrated and the summary, fsync, rename to the final name, fsync the directory; return path
        and checksum. A recording that saw no device time is placed at its timeline's (or the host's) time."""
        if self._device_now_us is None:
            if self._timeline is None:
                self._timeline = Timeline(time.time_ns(), 0)
                self._write_metadata()
            self._seen(self._timeline.device_anchor_us, 0)
        self._write_calibrated()
        self._w.finish()
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self._fh.close()
        self._closed = True
        os.replace(self.partial, self.final)
        fd = os.open(self.directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        return Finished(self.final, sha256_of(self.final), self.final.stat().st_size)

    def abort(self) -> None:
        """Close and delete the partial file (a failed or interrupted attempt)."""
        if not self._closed:
            self._fh.close()
            self._closed = True
        self.partial.unlink(missing_ok=True)


def _as_dict(value: Any) -> dict[str, Any]:
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except ValueError:
            return {}
    return value if isinstance(value, dict) else {}


def _name(enum_cls: Any, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return f"UNKNOWN_{int(value)}"


def fault_names(flags: int) -> str:
    """Comma-separated names of the set FaultFlag bits."""
    return ",".join(f.name for f in FaultFlag if f.name and int(flags) & int(f))
