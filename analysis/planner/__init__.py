"""Adaptive campaign planners (issue 17): a Gaussian-process surrogate and the strategies bench.planner runs."""
