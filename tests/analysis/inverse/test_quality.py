"""The acceptance check in small: on 100 random cases each search is within 1 % of the dense-grid optimum."""

from __future__ import annotations

import pytest

from analysis.inverse import ALGORITHMS, Selector
from analysis.inverse.check import brute_losses, quality, random_cases


@pytest.fixture(scope="module")
def cases_and_reference(brute):
    cases = random_cases(2024, 100)
    return cases, brute_losses(brute, cases)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_within_one_percent_of_brute_force(algorithm, analytic, cases_and_reference):
    from analysis.inverse.check import search_losses

    cases, reference = cases_and_reference
    loss, evaluations = search_losses(Selector(analytic, algorithm), cases)
    report = quality(algorithm, loss, reference)
    print(report.line(), f"evaluations mean {evaluations.mean():.0f}")
    assert report.share_within >= 0.95
