"""The sensor channels: each ADC sample field with its channel bit, signal name, unit and nominal scaling.

Read from domain/channels.toml (the one file of nominal scaling) and checked against the protocol: the channels are
the sample struct's fields that have a bit in the `channel` enum, in wire order. ALL_CHANNELS is computed from that
enum, so a ninth channel is switched on by adding it there and here (docs/architecture.md, "Adding a channel").
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import reduce
from pathlib import Path

from protocol.messages import SAMPLE_DTYPE
from protocol.messages import Channel as ChannelBit

SOURCE = Path(__file__).with_name("channels.toml")


@dataclass(frozen=True)
class Channel:
    """One ADC channel: value = (counts - zero_counts) * per_count, in `unit`; `signal` names it in units."""

    field: str  #: the sample field (protocol sample struct)
    signal: str  #: the physical signal's name (analysis.cycle_stats.Signals attribute)
    unit: str
    zero_counts: float
    per_count: float
    bit: ChannelBit  #: its CONFIGURE.channels bit
    tare: str = ""  #: the TARE_RESULT field holding its measured zero (load-cell axes only)


def _load() -> tuple[Channel, ...]:
    rows = tomllib.loads(SOURCE.read_text(encoding="utf-8"))["channel"]
    out = []
    for row in rows:
        bit = ChannelBit[row["field"].upper()]
        out.append(Channel(row["field"], row["signal"], row["unit"], float(row["zero_counts"]),
                           float(row["per_count"]), bit, row.get("tare", "")))
    fields = [c.field for c in out]
    wire = [n for n in SAMPLE_DTYPE.names if n.upper() in ChannelBit.__members__]
    bits = [b.name.lower() for b in ChannelBit]
    if fields != wire or sorted(fields) != sorted(bits):
        raise RuntimeError(f"{SOURCE}: channels {fields} differ from the protocol's sample fields with a channel bit "
                           f"{wire} (enum: {bits}); list every one, in wire order")
    return tuple(out)


CHANNELS: tuple[Channel, ...] = _load()
BY_FIELD = {c.field: c for c in CHANNELS}
FIELDS = tuple(c.field for c in CHANNELS)
#: CONFIGURE.channels with every sample channel on
ALL_CHANNELS = int(reduce(lambda a, b: a | b, (c.bit for c in CHANNELS)))
#: load-cell field -> its TARE_RESULT field
TARE_FIELDS = {c.field: c.tare for c in CHANNELS if c.tare}
