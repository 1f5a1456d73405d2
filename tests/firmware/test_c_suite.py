"""Runs the C test suite (cmocka under ASan/UBSan) and a bounded libFuzzer run through the firmware Makefile."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"


def _make(*args: str, timeout: int) -> subprocess.CompletedProcess[str]:
    if shutil.which("make") is None:
        pytest.fail("make is not installed: install build-essential libcmocka-dev libcjson-dev")
    return subprocess.run(["make", "-C", str(FIRMWARE), *args], capture_output=True, text=True, timeout=timeout)


def test_make_test_passes() -> None:
    """`make -C firmware test` builds every test_*.c, runs them all, and test_protocol passed its vectors."""
    out = _make("test", timeout=900)
    log = out.stdout + out.stderr
    assert out.returncode == 0, log[-6000:]
    assert "test_protocol" in log, "the protocol test did not run"
    passed = [int(n) for n in re.findall(r"\[  PASSED  \] (\d+) test", log)]
    assert passed and min(passed) > 0, log[-3000:]
    assert "FAILED" not in log, log[-6000:]


def test_make_fuzz_bounded_run() -> None:
    """`make -C firmware fuzz FUZZ_SECONDS=10` runs the three libFuzzer harnesses (frames, messages, commands)."""
    if shutil.which("clang-14") is None:
        pytest.fail("clang-14 is not installed: install clang-14 libclang-rt-14-dev (CI installs them)")
    out = _make("fuzz", "FUZZ_SECONDS=10", "FUZZ_REQUIRED=1", timeout=600)
    log = out.stdout + out.stderr
    assert out.returncode == 0, log[-6000:]
    runs = [int(n) for n in re.findall(r"stat::number_of_executed_units: (\d+)", log)]
    assert len(runs) == 3 and all(n > 1000 for n in runs), log[-3000:]
