"""The Foxglove layout for finbench recordings (docs/foxglove/finbench-layout.json, made by `layout()`).

Plots of /fin/calibrated in units (stroke and pitch with commanded over measured, forces, currents, power), the
device state and events as state transitions, and the commanded gait as a raw message. Every series is a Foxglove
message path `/topic.field` to a numeric field, plotted against the message timestamp (log time: device time on
the session's wall clock, domain.recording.timeline). `python -m bench.foxglove` rewrites the file;
tests/bench/test_foxglove_layout.py checks it is current and that every path names a topic and numeric field
that the recordings have. docs/viewing.md, "Foxglove".
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from domain.recording.schemas import CALIBRATED_UNITS

PATH = Path(__file__).resolve().parent.parent / "docs" / "foxglove" / "finbench-layout.json"
TOPIC = "/fin/calibrated"
#: panel id -> (title, fields of /fin/calibrated)
PLOTS = {
    "Plot!stroke": ("Stroke (deg): commanded and measured", ["cmd_stroke_deg", "stroke_deg"]),
    "Plot!pitch": ("Pitch (deg): commanded and measured", ["cmd_pitch_deg", "pitch_deg"]),
    "Plot!forces": ("Forces (N): thrust, lift, side", ["thrust_n", "lift_n", "side_n"]),
    "Plot!currents": ("Motor currents (A)", ["stroke_current_a", "pitch_current_a"]),
    "Plot!power": ("Electrical power (W)", ["power_w", "supply_v"]),
}
#: panel id -> (title, message paths): string fields shown as state transitions
STATES = {"StateTransitions!state": ("Device state and events", ["/fin/status.state", "/fin/events.kind"])}
RAW = {"RawMessages!gait": ("Commanded gait", "/fin/gait")}


def _label(field: str) -> str:
    """'commanded stroke (deg)', 'thrust (N)'."""
    name = field.rsplit("_", 1)[0].replace("cmd_", "commanded_").replace("_", " ")
    return f"{name} ({CALIBRATED_UNITS[field]})"


def _plot(title: str, fields: list[str]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [{"value": f"{TOPIC}.{f}", "enabled": True, "timestampMethod": "receiveTime",
                   "label": _label(f)} for f in fields],
        "showXAxisLabels": True, "showYAxisLabels": True, "showLegend": True, "legendDisplay": "floating",
        "showPlotValuesInLegend": True, "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
    }


def layout() -> dict[str, Any]:
    """The layout as Foxglove's JSON (configById, the panel tree, global variables, playback)."""
    config: dict[str, Any] = {pid: _plot(t, f) for pid, (t, f) in PLOTS.items()}
    for pid, (title, paths) in STATES.items():
        config[pid] = {"title": title, "paths": [{"value": p, "timestampMethod": "receiveTime"} for p in paths],
                       "isSynced": True}
    for pid, (title, topic) in RAW.items():
        config[pid] = {"title": title, "topicPath": topic, "diffEnabled": False, "diffMethod": "custom",
                       "diffTopicPath": "", "showFullMessageForDiff": False}
    ids = list(PLOTS)
    tree = {
        "direction": "column",
        "first": {"direction": "row", "first": ids[0], "second": ids[1], "splitPercentage": 50},
        "second": {
            "direction": "column",
            "first": ids[2],
            "second": {
                "direction": "column",
                "first": {"direction": "row", "first": ids[3], "second": ids[4], "splitPercentage": 50},
                "second": {"direction": "row", "first": next(iter(STATES)), "second": next(iter(RAW)),
                           "splitPercentage": 70},
                "splitPercentage": 60,
            },
            "splitPercentage": 33,
        },
        "splitPercentage": 25,
    }
    return {"configById": config, "globalVariables": {}, "userNodes": {}, "playbackConfig": {"speed": 1},
            "layout": tree}


def text() -> str:
    """The layout file's text."""
    return json.dumps(layout(), indent=2) + "\n"


if __name__ == "__main__":
    PATH.write_text(text(), encoding="utf-8")
    print(f"wrote {PATH}")
