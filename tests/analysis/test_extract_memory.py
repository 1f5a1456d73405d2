"""analysis.extract.retain_freed_memory: freed numpy arrays are reused without page faults (glibc), and a user's own
malloc settings are left alone."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CHURN = """
import resource, sys
import numpy as np
from analysis.extract import retain_freed_memory
retained = retain_freed_memory()
def churn():
    for _ in range(100):  # the sizes of one gait's arrays: ~2.4 MB, ~1 MB
        a = np.ones(300_000); b = a * 2.0; c = np.ones(120_000, np.int64); del a, b, c
churn()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
churn()
print(retained, resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _run(extra_env: dict[str, str]) -> tuple[str, int]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "GLIBC_TUNABLES"}
    out = subprocess.run([sys.executable, "-c", CHURN], env={**env, **extra_env, "PYTHONPATH": str(ROOT)},
                         capture_output=True, text=True, check=True).stdout.split()
    return out[0], int(out[1])


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's mallopt")
def test_freed_arrays_are_reused_without_page_faults() -> None:
    retained, faults = _run({})
    kept, faults_default = _run({"MALLOC_TRIM_THRESHOLD_": "131072"})  # glibc's default, set by the user
    assert retained == "True" and kept == "False"  # the user's setting is left alone
    assert faults_default > 10_000  # every fresh page of every array faults
    assert faults < faults_default / 20
