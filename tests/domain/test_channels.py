"""The sensor channels: read from domain/channels.toml, tied to the protocol's sample struct and channel enum."""

from __future__ import annotations

import pytest

from domain import channels
from domain.calibration import nominal
from protocol.messages import SAMPLE_DTYPE, Channel


def test_every_channel_bit_is_a_channel_and_all_channels_is_their_union() -> None:
    assert [c.bit for c in channels.CHANNELS] == list(Channel)
    union = 0
    for bit in Channel:
        union |= int(bit)
    assert channels.ALL_CHANNELS == union == 0xFF


def test_channels_are_the_sensor_fields_of_the_sample_in_wire_order() -> None:
    sensor_fields = [n for n in SAMPLE_DTYPE.names if n not in ("cmd_stroke", "cmd_pitch", "cycle")]
    assert list(channels.FIELDS) == sensor_fields


def test_nominal_scaling_comes_from_the_channel_table() -> None:
    cal = nominal()
    assert set(cal.channels) == set(channels.FIELDS)
    assert cal.channels["load_x"].to_units(32768 + 65536 // 20) == pytest.approx(1.0, abs=3.1e-4)  # 1 count: 0.3 mN
    assert cal.channels["supply"].to_units(65536) == pytest.approx(6.6)
    assert channels.TARE_FIELDS == {"load_x": "offset_x", "load_y": "offset_y", "load_z": "offset_z"}
