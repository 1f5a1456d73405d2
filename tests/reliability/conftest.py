"""Reliability suite plumbing: runs only when asked for by path, a profile (ci/full), and the figures table."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from report import FIGURES_FILE, format_table  # noqa: E402

#: ci: the bounded run `make reliability-ci` does; full: `make reliability` (longer fuzz, hours-long soak)
PROFILE = os.environ.get("FINBENCH_RELIABILITY", "ci")
FIGURES: dict[str, Any] = {"profile": PROFILE, "faults": [], "kill": {}, "fuzz": [], "bad_inputs": {}, "soak": {},
                           "integrity": {}, "bad_inputs_issue20": {}}


def _asked_for(config: pytest.Config) -> bool:
    for arg in config.invocation_params.args:
        path = Path(str(arg).split("::")[0])
        if not path.is_absolute():
            path = Path(config.invocation_params.dir) / path
        try:
            if path.resolve() == HERE or HERE in path.resolve().parents:
                return True
        except OSError:
            continue
    return False


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The fast suite (`python -m pytest`) leaves this folder out; `python -m pytest tests/reliability` runs it."""
    if _asked_for(config):
        return
    mine = [i for i in items if HERE in Path(str(i.path)).resolve().parents]
    if mine:
        config.hook.pytest_deselected(items=mine)
        items[:] = [i for i in items if i not in mine]


@pytest.fixture(scope="session")
def figures() -> dict[str, Any]:
    """The suite's figures, filled in by the tests and printed as the reliability table at the end."""
    return FIGURES


def pytest_terminal_summary(terminalreporter: Any) -> None:
    """Prints the reliability table (and writes it as JSON beside report.py) when this suite ran."""
    if not any(FIGURES[k] for k in ("faults", "kill", "fuzz", "bad_inputs", "soak", "integrity",
                                             "bad_inputs_issue20")):
        return
    FIGURES["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    out = Path(os.environ.get("FINBENCH_RELIABILITY_FIGURES", FIGURES_FILE))
    try:
        out.write_text(json.dumps(FIGURES, indent=1))
    except OSError:
        pass
    terminalreporter.write_sep("=", f"reliability figures ({PROFILE} profile)")
    terminalreporter.write_line(format_table(FIGURES))
