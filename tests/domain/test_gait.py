"""The gait type: Eq. 1 on one gait, clipping, its id, and its conversions to SET_GAIT, JSON and array rows."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from domain.gait import GAIT_COLUMNS, Gait, as_direction
from protocol.messages import Direction, SetGait

gaits = st.builds(
    Gait,
    st.floats(0.1, 3.0), st.floats(0.0, 60.0), st.floats(0.0, 60.0), st.floats(-90.0, 90.0),
    st.sampled_from([Direction.FORWARD, Direction.BACKWARD]),
)


def test_attainable_follows_eq1() -> None:
    # f = 2: stroke < 37 and pitch < 23, strictly; amplitude 0 (at rest) counts as inside
    assert Gait(2.0, 36.9, 22.9, 0.0).attainable
    assert not Gait(2.0, 37.0, 0.0, 0.0).attainable
    assert not Gait(2.0, 0.0, 23.0, 0.0).attainable
    assert Gait(0.75, 55.0, 55.0, 45.0).attainable


def test_clipping_cuts_each_amplitude_to_the_margin_inside_eq1() -> None:
    g = Gait(2.0, 55.0, 32.0, -22.5, Direction.BACKWARD).clipped(1.0)
    assert (g.stroke_amplitude_deg, g.pitch_amplitude_deg) == (36.0, 22.0)
    assert g.attainable and g.direction == Direction.BACKWARD and g.stroke_pitch_offset_deg == -22.5
    inside = Gait(1.0, 20.0, 10.0, 0.0)
    assert inside.clipped(1.0) == inside


def test_gait_id_is_the_documented_format() -> None:
    assert Gait(1.5, 32.5, 25.0, -22.5).gait_id(42) == "g0042_f1.500_s32.5_p25_o-22.5_fwd"
    assert Gait(2.0, 15.0, 0.0, 45.0, "backward").gait_id(7) == "g0007_f2.000_s15_p0_o45_bwd"


@pytest.mark.parametrize("spelling,expected", [
    ("forward", Direction.FORWARD), ("backward", Direction.BACKWARD), ("BWD", Direction.BACKWARD),
    (0, Direction.FORWARD), (1.0, Direction.BACKWARD), (Direction.BACKWARD, Direction.BACKWARD)])
def test_direction_has_one_encoding_whatever_the_spelling(spelling: object, expected: Direction) -> None:
    assert as_direction(spelling) is expected
    assert Gait(1.0, 10.0, 10.0, 0.0, spelling).direction is expected  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", ["sideways", 2, -1, "b"])
def test_an_unknown_direction_is_refused_by_name(bad: object) -> None:
    with pytest.raises(ValueError, match="direction"):
        as_direction(bad)


@given(gaits)
def test_every_conversion_round_trips(g: Gait) -> None:
    assert Gait.from_dict(g.to_dict()) == g
    assert Gait.from_row(g.to_row()) == g
    assert Gait.from_row(np.array(g.to_tuple())) == g
    assert g.to_dict()["direction"] == ("backward" if g.direction else "forward")
    assert list(g.to_dict()) == list(GAIT_COLUMNS)


@given(gaits, st.integers(0, 1000))
def test_set_gait_commands_this_gait_on_the_wire(g: Gait, cycles: int) -> None:
    msg = g.set_gait(cycles)
    back = SetGait.decode(msg.encode())
    assert back.cycles == cycles and back.direction == g.direction
    again = Gait.from_set_gait(back)
    for name in GAIT_COLUMNS[:4]:  # the wire carries float32
        assert getattr(again, name) == pytest.approx(getattr(g, name), rel=1e-6, abs=1e-5)
