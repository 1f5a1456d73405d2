"""Inverse gait selection (paper section "Inverse Control"): losses, feasible set, pattern searches, brute force."""

from analysis.inverse.losses import DEFAULT_STEPS, StepSizes, Weights
from analysis.inverse.search import ALGORITHMS, SearchConfig, SearchResult, Selector

__all__ = ["ALGORITHMS", "DEFAULT_STEPS", "SearchConfig", "SearchResult", "Selector", "StepSizes", "Weights"]
