"""Campaign planning: the paper's grid, orders, attainable-region policies and clear errors for bad files."""

from __future__ import annotations

from collections import Counter

import pytest

from bench import campaign as cp
from bench.cli_campaign import template_text
from domain.attainable import limits

MINIMAL = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-07"
operator = "ada"
device = "sim://pdms-1-10?seed=1"
"""


def test_template_defaults_plan_the_papers_864_gaits_in_table_order() -> None:
    config = cp.parse(template_text(), "template.toml")
    steps = cp.plan(config)
    assert len(steps) == 864
    assert [s.index for s in steps] == list(range(864))
    assert len({s.gait_id for s in steps}) == 864
    first, second = steps[0].gait, steps[1].gait
    assert (first.stroke_amplitude_deg, first.pitch_amplitude_deg, first.frequency_hz) == (0, 0, 0.75)
    assert (first.stroke_pitch_offset_deg, second.stroke_pitch_offset_deg) == (-22.5, 0.0)  # offset innermost
    assert steps[0].gait_id == "g0000_f0.750_s0_p0_o-22.5_fwd"
    assert all(s.action == "run" and s.gait == s.requested for s in steps)


def test_minimal_file_fills_every_default() -> None:
    config = cp.parse(MINIMAL, "m.toml")
    assert config.campaign_id == "pdms-1-10-fin-07"
    assert (config.cycles, config.sample_rate_hz, config.order, config.attainable_policy) == (10, 1000, "table", "run")
    assert len(cp.plan(config)) == 864


def test_skip_and_clip_policies_are_recorded_per_gait() -> None:
    skip = cp.plan(cp.parse(MINIMAL + '[attainable]\npolicy = "skip"\n'))
    clip = cp.plan(cp.parse(MINIMAL + '[attainable]\npolicy = "clip"\nclip_margin_deg = 1.0\n'))
    outside = [s for s in skip if not s.attainable]
    assert outside and all(s.action == "skip" for s in outside)
    assert all(s.action == "run" for s in skip if s.attainable)
    for s in clip:
        assert s.policy == "clip"
        if s.attainable:
            assert s.action == "run" and s.gait == s.requested
        else:
            assert s.action == "clip" and s.gait.attainable
            f = s.gait.frequency_hz
            assert s.gait.stroke_amplitude_deg <= max(0, float(limits(f)[0]) - 1.0) + 1e-9
    g = next(s for s in clip if s.requested.frequency_hz == 2.0 and s.requested.stroke_amplitude_deg == 55)
    assert g.gait.stroke_amplitude_deg == 36.0 and g.gait_id.split("_")[2] == "s36"


def test_shuffled_order_is_a_seeded_permutation() -> None:
    table = cp.plan(cp.parse(MINIMAL))
    a = cp.plan(cp.parse(MINIMAL + '[order]\nmode = "shuffled"\nseed = 3\n'))
    b = cp.plan(cp.parse(MINIMAL + '[order]\nmode = "shuffled"\nseed = 3\n'))
    c = cp.plan(cp.parse(MINIMAL + '[order]\nmode = "shuffled"\nseed = 4\n'))
    assert [s.gait for s in a] == [s.gait for s in b]
    assert [s.gait for s in a] != [s.gait for s in c]
    assert Counter(s.gait for s in a) == Counter(s.gait for s in table)


def test_blocked_order_groups_frequencies_ascending_keeping_table_order_within() -> None:
    steps = cp.plan(cp.parse(MINIMAL + '[order]\nmode = "blocked"\n'))
    freqs = [s.gait.frequency_hz for s in steps]
    assert freqs == sorted(freqs)
    block = [s.gait for s in steps if s.gait.frequency_hz == 1.0]
    table = [s.gait for s in cp.plan(cp.parse(MINIMAL)) if s.gait.frequency_hz == 1.0]
    assert block == table


def test_backward_twins_follow_their_forward_gait() -> None:
    steps = cp.plan(cp.parse(MINIMAL + '[grid]\ndirections = ["forward", "backward"]\n'))
    assert len(steps) == 1728
    assert steps[1].gait.direction_name == "backward" and steps[1].gait_id.endswith("_bwd")
    assert (steps[0].gait.frequency_hz, steps[0].gait.stroke_amplitude_deg) == (
        steps[1].gait.frequency_hz, steps[1].gait.stroke_amplitude_deg)


def test_tare_policies() -> None:
    every = cp.parse(MINIMAL)
    once = cp.parse(MINIMAL + '[tare]\npolicy = "once"\n')
    nth = cp.parse(MINIMAL + '[tare]\npolicy = "every_n"\nevery_n = 3\n')
    assert [cp.tare_due(every, i) for i in range(4)] == [True] * 4
    assert [cp.tare_due(once, i) for i in range(4)] == [True, False, False, False]
    assert [cp.tare_due(nth, i) for i in range(4)] == [True, False, False, True]


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ('[order]\nmode = "random"\n', "'order.mode' = 'random' is not allowed; allowed values: table, shuffled"),
        ('[gait]\ncycles = "ten"\n', "'gait.cycles' must be an integer"),
        ("[gait]\ncycles = 0\n", "'gait.cycles' = 0 is out of range"),
        ("[gait]\ncycels = 3\n", "'gait.cycels' is not a known key"),
        ("[grids]\nx = 1\n", "'grids' is not a known table"),
        ('[grid]\nfrequency_hz = [1.0, "2"]\n', "'grid.frequency_hz' must be a non-empty list of numbers"),
        ("[grid]\nstroke_amplitude_deg = [10, 70]\n", "'grid.stroke_amplitude_deg' has 70 outside [0, 60]"),
        ('[grid]\ndirections = ["sideways"]\n', "'grid.directions'"),
        ('[attainable]\npolicy = "maybe"\n', "allowed values: run, skip, clip"),
        ("[gait]\nmax_sample_loss = true\n", "'gait.max_sample_loss' must be a number"),
    ],
)
def test_bad_values_name_the_file_key_and_allowed_values(extra: str, needle: str) -> None:
    with pytest.raises(cp.CampaignError) as info:
        cp.parse(MINIMAL + extra, "bad.toml")
    assert str(info.value).startswith("bad.toml: ")
    assert needle in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_required_key_and_bad_material() -> None:
    with pytest.raises(cp.CampaignError, match="'campaign.fin_id' is required"):
        cp.parse(MINIMAL.replace('fin_id = "fin-07"', ""), "x.toml")
    with pytest.raises(cp.CampaignError, match="allowed values: rigid, pdms-1-10, pdms-1-20"):
        cp.parse(MINIMAL.replace('material = "pdms-1-10"', 'material = "steel"'), "x.toml")
    with pytest.raises(cp.CampaignError, match="not valid TOML"):
        cp.parse("[campaign\n", "x.toml")


def test_device_override_and_checksum() -> None:
    config = cp.parse(MINIMAL, "m.toml", device_override="/dev/ttyACM3")
    assert config.device == "/dev/ttyACM3"
    assert config.source_sha256 == cp.parse(MINIMAL).source_sha256 != cp.parse(MINIMAL + "\n").source_sha256


def test_the_commented_template_states_every_default_as_the_campaign_type_has_it() -> None:
    config = cp.parse(template_text(), "template.toml")
    for key, default in cp.D.items():
        if key not in ("checklist", "source_path", "source_text", "calibration_file"):
            assert getattr(config, key) == default, key
    assert config.grid == {k: list(v) for k, v in cp.PAPER_GRID.items()}


def test_sampling_limits_are_the_protocols() -> None:
    from protocol.messages import LIMITS

    hi = int(LIMITS[("CONFIGURE", "block_samples")][1])
    assert cp.parse(MINIMAL + f"[sampling]\nblock_samples = {hi}\n").block_samples == hi
    with pytest.raises(cp.CampaignError, match=rf"block_samples.*\[1, {hi}\]"):
        cp.parse(MINIMAL + f"[sampling]\nblock_samples = {hi + 1}\n")
