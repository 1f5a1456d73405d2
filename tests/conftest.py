"""Shared pytest fixtures: paths of the repository and the shared protocol vectors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
VECTORS = ROOT / "protocol" / "vectors"


def load_vectors(name: str) -> list[dict[str, Any]]:
    """The 'vectors' list of protocol/vectors/<name>.json."""
    return json.loads((VECTORS / f"{name}.json").read_text())["vectors"]


@pytest.fixture(scope="session")
def valid_vectors() -> list[dict[str, Any]]:
    """Every valid message vector."""
    return load_vectors("valid")


@pytest.fixture(scope="session")
def malformed_vectors() -> list[dict[str, Any]]:
    """Every malformed stream vector."""
    return load_vectors("malformed")


@pytest.fixture(scope="session")
def fin_sim() -> Path:
    """The host build of the firmware (fin-sim), built now if needed; a build failure fails the test."""
    import subprocess

    from bench.transport import fin_sim_path

    proc = subprocess.run(["make", "-C", str(ROOT / "firmware"), "host"], capture_output=True, text=True)
    if proc.returncode != 0 or not fin_sim_path().exists():
        pytest.fail(f"could not build fin-sim (make -C firmware host):\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")
    return fin_sim_path()
