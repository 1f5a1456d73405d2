"""`finbench closed-loop` refuses bad input before it creates anything: one line, a non-zero exit, no OUT made
(--cycles below 1, non-finite mission values, zero threads, --risk/--max-spread on a model without intervals, a
device URL naming another fin material than --material, an --out in a campaign directory)."""

from __future__ import annotations

from pathlib import Path

import pytest
from click.testing import CliRunner

from bench.cli import main
from tests.analysis.inverse.interval_models import linear_models
from tests.cli_refusal import one_error as _one_error


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return linear_models(tmp_path_factory.mktemp("interval_models"))


def _fly(out: Path, *args: str, plant: tuple[str, ...] = ("--plant", "analytic")):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(main, ["closed-loop", *plant, "--out", str(out), *args])


@pytest.mark.parametrize("cycles", ["0", "-3"])
def test_fewer_than_one_cycle_is_refused_before_out_is_made(tmp_path: Path, cycles: str) -> None:
    line = _one_error(_fly(tmp_path / "cl5", "--cycles", cycles))
    assert "'--cycles'" in line and "x>=1" in line
    assert not (tmp_path / "cl5").exists()
    assert _fly(tmp_path / "cl5", "--cycles", "3").exit_code == 0  # the next run into it is not refused


@pytest.mark.parametrize("mission", ["speed:nan", "speed:inf", "position:0:0,10:nan", "position:0:0,nan:1"])
def test_a_non_finite_mission_is_refused(tmp_path: Path, mission: str) -> None:
    line = _one_error(_fly(tmp_path / "run", "--mission", mission, "--cycles", "3"))
    assert "finite" in line and mission in line
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize("mission", ["speed:1e308", "speed:-11", "position:0:0,10:1e308"])
def test_a_mission_speed_far_beyond_any_fin_is_refused(tmp_path: Path, mission: str) -> None:
    res = _fly(tmp_path / "run", "--mission", mission, "--cycles", "3")
    if mission.startswith("position"):  # a far position is flown at the position loop's speed limit
        assert res.exit_code == 0, res.output
        return
    line = _one_error(res)  # speed:1e308 exited 0 with every request saturated
    assert "|speed| <= 10 m/s" in line and f"{float(mission.split(':')[1]):g}" in line, line
    assert not (tmp_path / "run").exists()


def test_a_negative_seed_is_refused(tmp_path: Path) -> None:
    line = _one_error(_fly(tmp_path / "run", "--seed", "-1", "--cycles", "3"))  # was numpy's traceback
    assert line == "Error: Invalid value for '--seed': -1 is not in the range x>=0." and not (tmp_path / "run").exists()


def test_zero_threads_are_refused(tmp_path: Path) -> None:
    line = _one_error(_fly(tmp_path / "run", "--threads", "0"))
    assert "'--threads': 0 is not in the range 1<=x<=256" in line and not (tmp_path / "run").exists()


@pytest.mark.parametrize("limit", [["--risk", "1"], ["--max-spread", "0.01"]])
def test_risk_on_selector_models_without_intervals_is_refused(tmp_path: Path, models: dict[str, Path],
                                                             limit: list[str]) -> None:
    line = _one_error(_fly(tmp_path / "run", "--models", str(models["none"]), "--family", "linear", *limit))
    assert "need a model with prediction intervals" in line and f"{models['none']} (pdms-1-10, linear)" in line
    assert not (tmp_path / "run").exists()
    line = _one_error(_fly(tmp_path / "run", *limit))  # the analytic selector: no sigma either
    assert "analytic (pdms-1-10) has none" in line


def test_max_power_on_selector_models_without_intervals_says_it_is_judged_on_the_mean(tmp_path: Path) -> None:
    res = _fly(tmp_path / "run", "--max-power", "5", "--cycles", "3")
    assert res.exit_code == 0, res.output
    assert "judged on the predicted mean power" in res.stderr


@pytest.mark.parametrize("url", ["sim://rigid?speed=max", "sim://pdms-1-20", "qemu://rigid"])
def test_a_device_of_another_material_is_refused_before_it_opens(tmp_path: Path, models: dict[str, Path],
                                                                 url: str) -> None:
    res = _fly(tmp_path / "run", "--models", str(models["none"]), "--family", "linear", "--material", "pdms-1-10",
               plant=("--device", url))
    line = _one_error(res)
    named = url.split("://")[1].split("?")[0]
    assert f"--device {url} is a {named} fin but --material is pdms-1-10" in line and f"--material {named}" in line
    assert not (tmp_path / "run").exists()


def test_a_campaign_directory_is_refused_as_out(tmp_path: Path) -> None:
    from bench.journal import JOURNAL_NAME

    campaign = tmp_path / "campaign"
    campaign.mkdir()
    (campaign / JOURNAL_NAME).write_text("")
    for out in (campaign, campaign / "loop"):
        line = _one_error(_fly(out, "--cycles", "3"))
        assert f"the campaign directory {campaign}" in line and "nothing was written" in line
    assert sorted(p.name for p in campaign.iterdir()) == [JOURNAL_NAME]
