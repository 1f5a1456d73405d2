"""Protobuf types of the recording channels (package `finbench`), built at run time with descriptor_pb2."""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from domain.channels import CHANNELS
from protocol.messages import SAMPLE_DTYPE

_F = descriptor_pb2.FieldDescriptorProto
_SCALAR = {
    "uint32": _F.TYPE_UINT32,
    "uint64": _F.TYPE_UINT64,
    "fixed32": _F.TYPE_FIXED32,
    "sint32": _F.TYPE_SINT32,
    "float": _F.TYPE_FLOAT,
    "double": _F.TYPE_DOUBLE,
    "bool": _F.TYPE_BOOL,
    "string": _F.TYPE_STRING,
    "bytes": _F.TYPE_BYTES,
}

#: sample field -> protobuf type of its packed repeated field in SampleBlock
SAMPLE_FIELD_TYPES = {name: ("sint32" if SAMPLE_DTYPE[name].kind == "i" else "uint32") for name in SAMPLE_DTYPE.names}

#: message name -> [(field name, type, repeated)], field numbers in list order from 1.
MESSAGES: dict[str, list[tuple[str, str, bool]]] = {
    "SampleBlock": [("first_index", "uint32", False), ("t0_us", "uint64", False), ("period_us", "uint32", False),
                    ("count", "uint32", False)]
    + [(name, kind, True) for name, kind in SAMPLE_FIELD_TYPES.items()],
    "Event": [("kind", "string", False), ("kind_id", "uint32", False), ("device_time_us", "uint64", False),
              ("cycle", "uint32", False), ("sample_index", "uint32", False)],
    "Status": [("state", "string", False), ("state_id", "uint32", False), ("fault_flags", "uint32", False),
               ("faults", "string", False), ("device_time_us", "uint64", False), ("samples_dropped", "uint32", False)],
    "Gait": [("index", "uint32", False), ("gait_id", "string", False), ("frequency_hz", "double", False),
             ("stroke_amplitude_deg", "double", False), ("pitch_amplitude_deg", "double", False),
             ("stroke_pitch_offset_deg", "double", False), ("direction", "string", False), ("cycles", "uint32", False),
             ("attainable", "bool", False), ("policy", "string", False), ("action", "string", False),
             ("requested_stroke_amplitude_deg", "double", False), ("requested_pitch_amplitude_deg", "double", False)],
    "Tare": [("offset_x", "float", False), ("offset_y", "float", False), ("offset_z", "float", False),
             ("samples", "uint32", False)],
    "Truth": [("cycle", "uint32", False), ("thrust_n", "float", False), ("lift_n", "float", False),
              ("side_n", "float", False), ("power_w", "float", False), ("stroke_amplitude_deg", "float", False),
              ("pitch_amplitude_deg", "float", False)],
    "LinkStats": [("framing", "uint32", False), ("length", "uint32", False), ("crc", "uint32", False),
                  ("unknown_type", "uint32", False), ("sequence_gap", "uint32", False),
                  ("frames_lost", "uint32", False), ("samples_expected", "uint64", False),
                  ("samples_received", "uint64", False), ("samples_lost", "uint64", False),
                  ("samples_dropped_device", "uint64", False)],
    "RawBytes": [("offset", "uint64", False), ("data", "bytes", False)],
    "LoopCycle": [("cycle", "uint32", False), ("request_n", "double", False),
                  ("predicted_thrust_n", "double", False), ("predicted_thrust_lo_n", "double", False),
                  ("predicted_thrust_hi_n", "double", False), ("predicted_power_w", "double", False),
                  ("predicted_power_lo_w", "double", False), ("predicted_power_hi_w", "double", False),
                  ("measured_thrust_n", "double", False), ("measured_power_w", "double", False),
                  ("inside_domain", "bool", False)],
}

#: /fin/calibrated (domain.recording.calibrated): one sample in engineering units, the unit ending each name (its time
#: is the message's log_time); fixed-width fields (fixed32, float)
CALIBRATED_UNITS: dict[str, str] = {
    "stroke_deg": "deg", "pitch_deg": "deg", "cmd_stroke_deg": "deg", "cmd_pitch_deg": "deg",
    **{c.signal: c.unit for c in CHANNELS if c.signal not in ("stroke_deg", "pitch_deg")}, "power_w": "W"}
MESSAGES["CalibratedSample"] = [("sample_index", "fixed32", False), ("cycle", "fixed32", False)] + [
    (n, "float", False) for n in CALIBRATED_UNITS]
#: topic -> message name (docs/architecture.md, "Recording")
TOPICS = {
    "/fin/samples": "SampleBlock",
    "/fin/events": "Event",
    "/fin/status": "Status",
    "/fin/gait": "Gait",
    "/fin/tare": "Tare",
    "/fin/truth": "Truth",
    "/fin/link": "LinkStats",
    "/raw/tx": "RawBytes",
    "/raw/rx": "RawBytes",
}
#: topics registered on their first message only (a campaign's gait recordings do not carry them)
LAZY_TOPICS = {
    "/loop/cycle": "LoopCycle",  #: a closed loop's decision per cycle: predicted interval beside the measured means
    "/fin/calibrated": "CalibratedSample",  #: samples in units (written at finish; absent with calibrated_hz = 0)
}


def file_descriptor() -> descriptor_pb2.FileDescriptorProto:
    """The `finbench_recording.proto` file, as a descriptor."""
    fdp = descriptor_pb2.FileDescriptorProto(name="finbench_recording.proto", package="finbench", syntax="proto3")
    for name, fields in MESSAGES.items():
        msg = fdp.message_type.add(name=name)
        for number, (fname, kind, repeated) in enumerate(fields, 1):
            label = _F.LABEL_REPEATED if repeated else _F.LABEL_OPTIONAL
            msg.field.add(name=fname, number=number, type=_SCALAR[kind], label=label)
    return fdp


def _build() -> dict[str, Any]:
    pool = descriptor_pool.DescriptorPool()
    pool.Add(file_descriptor())
    return {name: message_factory.GetMessageClass(pool.FindMessageTypeByName(f"finbench.{name}")) for name in MESSAGES}


#: message name -> generated protobuf class
CLASSES: dict[str, Any] = _build()
SampleBlock = CLASSES["SampleBlock"]
Event = CLASSES["Event"]
Status = CLASSES["Status"]
Gait = CLASSES["Gait"]
Tare = CLASSES["Tare"]
Truth = CLASSES["Truth"]
LinkStats = CLASSES["LinkStats"]
LoopCycle = CLASSES["LoopCycle"]
RawBytes = CLASSES["RawBytes"]
CalibratedSample = CLASSES["CalibratedSample"]
