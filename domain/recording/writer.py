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

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_protobuf.schema import register_schema

from domain import __version__
from domain.checksum import sha256_of
from domain.gait import Gait
from domain.recording import FORMAT_VERSION, METADATA_NAME, can_frames, schemas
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
    """Writes one gait's recording. Use `finish()` to publish it, `abort()` to throw the partial file away."""

    def __init__(self, directory: str | Path, gait_id: str, metadata: dict[str, Any],
                 attachments: dict[str, tuple[str, bytes]] | None = None, log_time_ns: int = 0,
                 compression: CompressionType = CompressionType.ZSTD, chunk_size: int = CHUNK_SIZE) -> None:
        """Open `DIR/.GAIT_ID.mcap.partial`; metadata values that are not strings are stored as JSON.

        `attachments` maps a name to (media type, bytes), e.g. {"campaign.toml": ("application/toml", text)}.
        """
        self.directory = Path(directory)
        self.gait_id = gait_id
        self.partial = self.directory / partial_name(gait_id)
        self.final = self.directory / final_name(gait_id)
        self._fh = open(self.partial, "wb")  # noqa: SIM115 - closed in finish/abort
        # data-section CRC on too (the reader checks it with the chunk and summary CRCs: any changed byte is noticed)
        self._w = McapWriter(self._fh, chunk_size=chunk_size, compression=compression, enable_data_crcs=True)
        self._w.start(profile="", library="finbench")
        self._channels: dict[str, int] = {}
        schema_ids: dict[str, int] = {}
        for topic, name in schemas.TOPICS.items():
            if name not in schema_ids:
                schema_ids[name] = register_schema(self._w, schemas.CLASSES[name])
            self._channels[topic] = self._w.register_channel(topic, "protobuf", schema_ids[name])
        self._raw_offset = {"/raw/tx": 0, "/raw/rx": 0}
        self._seq: dict[str, int] = dict.fromkeys([*schemas.TOPICS, can_frames.TOPIC], 0)
        strings = {k: v if isinstance(v, str) else json.dumps(v, sort_keys=True) for k, v in metadata.items()}
        self._w.add_metadata(METADATA_NAME, strings)
        for name, (media_type, data) in (attachments or {}).items():
            self._w.add_attachment(log_time_ns, log_time_ns, name, media_type, data)
        self.samples_received = 0
        self._closed = False

    # ------------------------------------------------------------------ channels

    def _put(self, topic: str, message: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        self._seq[topic] += 1
        self._w.add_message(self._channels[topic], log_time_ns, message.SerializeToString(),
                            log_time_ns if publish_time_ns is None else publish_time_ns, self._seq[topic])

    def can_frame(self, frame: Any, log_time_ns: int) -> None:
        """One raw CAN frame seen on the bus (a domain.recording.can_frames.CapturedFrame), for can-export.

        The /can/frames channel is registered on the first frame, so serial recordings do not carry it.
        """
        if can_frames.TOPIC not in self._channels:
            self._channels[can_frames.TOPIC] = can_frames.register(self._w)
        self._seq[can_frames.TOPIC] += 1
        self._w.add_message(self._channels[can_frames.TOPIC], log_time_ns, can_frames.encode(frame), log_time_ns,
                            self._seq[can_frames.TOPIC])

    def loop_cycle(self, values: dict[str, Any], log_time_ns: int) -> None:
        """A closed loop's cycle (schemas.MESSAGES["LoopCycle"] fields: the decision's predicted interval beside
        the measured cycle means); /loop/cycle is registered on the first one."""
        topic = "/loop/cycle"
        if topic not in self._channels:
            cls = schemas.CLASSES[schemas.LAZY_TOPICS[topic]]
            self._channels[topic] = self._w.register_channel(topic, "protobuf", register_schema(self._w, cls))
            self._seq[topic] = 0
        names = [name for name, _, _ in schemas.MESSAGES["LoopCycle"]]
        self._put(topic, schemas.LoopCycle(**{k: values[k] for k in names}), log_time_ns)

    def raw(self, direction: str, data: bytes, log_time_ns: int) -> None:
        """Bytes as written to (`tx`) or read from (`rx`) the device, in the chunks they moved in."""
        topic = f"/raw/{direction}"
        self._put(topic, schemas.RawBytes(offset=self._raw_offset[topic], data=data), log_time_ns)
        self._raw_offset[topic] += len(data)

    def samples(self, msg: Any, log_time_ns: int) -> None:
        """A SAMPLES frame as one SampleBlock (packed repeated field per sample field)."""
        items = msg.samples
        block = schemas.SampleBlock(first_index=msg.first_index, t0_us=msg.t0_us, period_us=msg.period_us,
                                    count=len(items), **{n: items[n].tolist() for n in SAMPLE_DTYPE.names})
        self._put("/fin/samples", block, log_time_ns, msg.t0_us * 1000)
        self.samples_received += len(items)

    def event(self, msg: Any, log_time_ns: int) -> None:
        kind = _name(EventKind, msg.kind)
        self._put("/fin/events", schemas.Event(kind=kind, kind_id=int(msg.kind), device_time_us=msg.device_time_us,
                                               cycle=msg.cycle, sample_index=msg.sample_index),
                  log_time_ns, msg.device_time_us * 1000)

    def status(self, msg: Any, log_time_ns: int) -> None:
        self._put("/fin/status", schemas.Status(state=_name(State, msg.state), state_id=int(msg.state),
                                                fault_flags=int(msg.fault_flags), faults=fault_names(msg.fault_flags),
                                                device_time_us=msg.device_time_us,
                                                samples_dropped=msg.samples_dropped),
                  log_time_ns, msg.device_time_us * 1000)

    def tare(self, msg: Any, log_time_ns: int) -> None:
        self._put("/fin/tare", schemas.Tare(offset_x=msg.offset_x, offset_y=msg.offset_y, offset_z=msg.offset_z,
                                            samples=msg.samples), log_time_ns)

    def truth(self, msg: Any, log_time_ns: int) -> None:
        fields = {name: getattr(msg, name) for name, _, _ in schemas.MESSAGES["Truth"]}
        self._put("/fin/truth", schemas.Truth(**fields), log_time_ns)

    def gait(self, step: dict[str, Any], cycles: int, log_time_ns: int) -> None:
        """The commanded gait and its attainable-region decision: a campaign step's JSON form (GaitStep.to_dict())."""
        requested = Gait.from_dict(step["requested"])
        self._put("/fin/gait", schemas.Gait(
            index=step["index"], gait_id=step["gait_id"], **Gait.from_dict(step["gait"]).to_dict(), cycles=cycles,
            attainable=step["attainable"], policy=step["policy"], action=step["action"],
            requested_stroke_amplitude_deg=requested.stroke_amplitude_deg,
            requested_pitch_amplitude_deg=requested.pitch_amplitude_deg), log_time_ns)

    def link_stats(self, stats: dict[str, int], log_time_ns: int) -> None:
        """Decoder error counts and sample accounting (keys: the LinkStats fields; missing ones are 0)."""
        names = [name for name, _, _ in schemas.MESSAGES["LinkStats"]]
        self._put("/fin/link", schemas.LinkStats(**{k: int(stats.get(k, 0)) for k in names}), log_time_ns)

    DISPATCH = {"SAMPLES": "samples", "EVENT": "event", "STATUS": "status", "TARE_RESULT": "tare",
                "SIM_TRUTH": "truth"}

    def frame(self, msg: Any, log_time_ns: int) -> None:
        """Record a decoded device message on its channel (ACK/NACK/INFO live in /raw/rx only)."""
        method = self.DISPATCH.get(type(msg).NAME)
        if method is not None:
            getattr(self, method)(msg, log_time_ns)

    # ------------------------------------------------------------------ completion

    def finish(self) -> Finished:
        """Write the summary, fsync, rename to the final name, fsync the directory; return path and checksum."""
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


def _name(enum_cls: Any, value: int) -> str:
    try:
        return enum_cls(value).name
    except ValueError:
        return f"UNKNOWN_{int(value)}"


def fault_names(flags: int) -> str:
    """Comma-separated names of the set FaultFlag bits."""
    return ",".join(f.name for f in FaultFlag if f.name and int(flags) & int(f))
