"""Shared fixtures for the inverse tests: the analytic model and its brute force (built once)."""

from __future__ import annotations

import pytest

from analysis.inverse.brute import BruteForce
from analysis.inverse.forward import AnalyticModel


@pytest.fixture(scope="session")
def analytic() -> AnalyticModel:
    """The analytic model of the PDMS 1:10 stand-in."""
    return AnalyticModel("pdms-1-10")


@pytest.fixture(scope="session")
def brute(analytic: AnalyticModel) -> BruteForce:
    """Brute force over the dense grid for the analytic model."""
    return BruteForce(analytic)
