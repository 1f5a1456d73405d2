"""The Foxglove layout (issue 19): current with bench.foxglove, a well-formed panel tree, and every message path a
topic and field the recordings have (numeric for plots), per Foxglove's message path and Plot panel rules."""

from __future__ import annotations

import json

import pytest
from google.protobuf import descriptor_pb2
from mcap.reader import make_reader

from bench import foxglove
from tests.analysis.sim_campaign import run_campaign
from tests.domain.test_recording_format import CAMPAIGN

NUMERIC = {descriptor_pb2.FieldDescriptorProto.TYPE_FLOAT, descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
           descriptor_pb2.FieldDescriptorProto.TYPE_FIXED32, descriptor_pb2.FieldDescriptorProto.TYPE_UINT32,
           descriptor_pb2.FieldDescriptorProto.TYPE_UINT64, descriptor_pb2.FieldDescriptorProto.TYPE_SINT32}
PANEL_TYPES = {"Plot", "StateTransitions", "RawMessages"}  #: Foxglove's panel ids used (the part before '!')


def _leaves(node: object) -> list[str]:
    if isinstance(node, str):
        return [node]
    assert isinstance(node, dict) and node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    return _leaves(node["first"]) + _leaves(node["second"])


@pytest.fixture(scope="module")
def fields(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, int]]:
    """topic -> field -> protobuf type, from a real format-2 recording's channels and schemas."""
    out = run_campaign(tmp_path_factory.mktemp("fox") / "c", CAMPAIGN.replace("frequency_hz = [1.5, 2.0]",
                                                                               "frequency_hz = [2.0]"))
    with open(next(out.glob("*.mcap")), "rb") as fh:
        summary = make_reader(fh).get_summary()
    table: dict[str, dict[str, int]] = {}
    for c in summary.channels.values():
        schema = summary.schemas[c.schema_id]
        fds = descriptor_pb2.FileDescriptorSet.FromString(schema.data)
        name = schema.name.split(".")[-1]
        msg = next(m for f in fds.file for m in f.message_type if m.name == name)
        table[c.topic] = {f.name: f.type for f in msg.field}
    return table


def test_the_shipped_layout_is_current() -> None:
    assert foxglove.PATH.read_text(encoding="utf-8") == foxglove.text()


def test_the_layout_follows_foxgloves_rules(fields: dict[str, dict[str, int]]) -> None:
    doc = json.loads(foxglove.PATH.read_text(encoding="utf-8"))
    config = doc["configById"]
    leaves = _leaves(doc["layout"])
    assert sorted(leaves) == sorted(config) and len(set(leaves)) == len(leaves)
    for pid, panel in config.items():
        kind = pid.split("!")[0]
        assert kind in PANEL_TYPES, pid
        if kind == "RawMessages":
            assert panel["topicPath"] in fields
            continue
        for p in panel["paths"]:
            topic, _, field = p["value"].partition(".")
            assert topic.startswith("/") and topic in fields, p["value"]
            assert field in fields[topic], p["value"]
            assert p["timestampMethod"] == "receiveTime"  # Foxglove's log time: device time on the wall clock
            if kind == "Plot":
                assert fields[topic][field] in NUMERIC, p["value"]  # Plot paths point to numeric fields
                unit = foxglove.CALIBRATED_UNITS[field]
                assert p["label"].endswith(f"({unit})") and p["enabled"]
        if kind == "Plot":
            assert panel["xAxisVal"] == "timestamp"
    stroke = [p["value"] for p in config["Plot!stroke"]["paths"]]
    assert stroke == ["/fin/calibrated.cmd_stroke_deg", "/fin/calibrated.stroke_deg"]  # overlaid in one plot
