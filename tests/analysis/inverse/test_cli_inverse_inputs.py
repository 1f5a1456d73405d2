"""`finbench inverse` refuses, in one line with the fix and a non-zero exit, what it cannot honour: --risk and
--max-spread on a model without prediction intervals (they would change nothing), a non-finite thrust request or
current gait, and a current gait outside the gait box; --max-power on such a model is judged on the mean, and says
so."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from bench.cli import main
from tests.analysis.inverse.interval_models import linear_models
from tests.cli_refusal import one_error as _one_error

CURRENT = "1.5,30,25,0"


@pytest.fixture(scope="module")
def models(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    return linear_models(tmp_path_factory.mktemp("interval_models"))


def _inverse(models: str | Path, *args: str, current: str = CURRENT):  # type: ignore[no-untyped-def]
    return CliRunner().invoke(main, ["inverse", str(models), "--current", current, *args])


@pytest.mark.parametrize("limit", [["--risk", "2"], ["--max-spread", "0.01"], ["--risk", "2", "--max-spread", "0.01"]])
def test_risk_and_max_spread_on_a_model_without_intervals_are_refused(models: dict[str, Path],
                                                                     limit: list[str]) -> None:
    res = _inverse(models["none"], "--family", "linear", "--target", "0.8", *limit)
    line = _one_error(res)
    assert "--risk/--max-spread need a model with prediction intervals" in line
    assert f"{models['none']} (pdms-1-10, linear) has none" in line and "--calibration" in line
    assert len(res.output.strip().splitlines()) == 1, res.output


def test_risk_on_the_analytic_model_is_refused(models: dict[str, Path]) -> None:
    line = _one_error(_inverse("analytic", "--target", "0.8", "--risk", "1"))
    assert "need a model with prediction intervals; analytic (pdms-1-10) has none" in line


def test_risk_on_a_model_with_intervals_still_chooses(models: dict[str, Path]) -> None:
    res = _inverse(models["random"], "--family", "linear", "--target", "0.8", "--risk", "2", "--max-spread", "5",
                   "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout.strip().splitlines()[-1])["risk"] == 2.0


def test_max_power_on_a_model_without_intervals_is_judged_on_the_mean_and_says_so() -> None:
    plain = _inverse("analytic", "--target", "0.8", "--json")
    capped = _inverse("analytic", "--target", "0.8", "--max-power", "0.4", "--json")
    assert plain.exit_code == 0 and capped.exit_code == 0, capped.output
    p, c = (json.loads(r.stdout.strip().splitlines()[-1]) for r in (plain, capped))
    assert p["predicted_power_w"] > 0.4 >= c["predicted_power_w"]  # the ceiling acts, on the mean power
    assert "judged on the predicted mean power" in capped.stderr and "analytic (pdms-1-10)" in capped.stderr
    line = _one_error(_inverse("analytic", "--target", "0.8", "--max-power", "0.0001"))
    assert "no gait" in line and "judged on the predicted mean power" in line


@pytest.mark.parametrize("target", ["nan", "inf", "-inf"])
def test_a_non_finite_target_is_refused(target: str) -> None:
    line = _one_error(_inverse("analytic", "--target", target))
    assert "--target" in line and "finite" in line and "domain" not in line


@pytest.mark.parametrize("target", ["1e308", "-1e308", "100.5"])
def test_a_target_far_beyond_any_fin_is_refused(target: str) -> None:
    line = _one_error(_inverse("analytic", "--target", target))  # 1e308 exited 0 with an absurd thrust loss
    assert "--target" in line and "|target| <= 100 N" in line and f"{float(target):g}" in line, line
    assert _inverse("analytic", "--target", "-100").exit_code == 0  # the bound itself is a request


@pytest.mark.parametrize("current", ["nan,30,25,0", "1.5,nan,25,0", "1.5,30,inf,0", "1.5,30,25,-inf"])
def test_a_non_finite_current_gait_is_refused(current: str) -> None:
    line = _one_error(_inverse("analytic", "--target", "0.5", current=current))
    assert "--current" in line and "finite" in line and "domain" not in line


@pytest.mark.parametrize("current, what", [("9,300,25,0", "frequency 9 Hz"), ("1.5,300,25,0", "stroke 300 deg"),
                                           ("1.5,30,-5,0", "pitch -5 deg"), ("1.5,30,25,90", "offset 90 deg"),
                                           ("0.5,30,25,0", "frequency 0.5 Hz")])
def test_a_current_gait_outside_the_gait_box_is_refused(current: str, what: str) -> None:
    line = _one_error(_inverse("analytic", "--target", "0.5", current=current))
    assert f"{what} in {current!r} is outside the gait box" in line and "frequency 0.75..2 Hz" in line


def test_the_edges_of_the_gait_box_are_a_current_gait() -> None:
    for current in ("0.75,0,0,-22.5", "2,55,55,45,1"):
        assert _inverse("analytic", "--target", "0.5", current=current).exit_code == 0


@pytest.mark.parametrize("threads", ["0", "257", "99999999999"])  # 99999999999 was 'Overflow when unpacking long'
def test_threads_outside_1_to_256_are_refused(threads: str) -> None:
    res = _inverse("analytic", "--target", "0.5", "--threads", threads)
    assert _one_error(res) == f"Error: Invalid value for '--threads': {threads} is not in the range 1<=x<=256."


@pytest.mark.parametrize("steps", ["nan,10,10,22.5", "0.25,inf,10,22.5", "0.25,10,10,-inf", "a,10,10,22.5"])
def test_non_finite_step_sizes_are_refused(steps: str) -> None:
    line = _one_error(_inverse("analytic", "--target", "0.5", "--steps", steps))
    assert "step sizes must be" in line and "Traceback" not in line
