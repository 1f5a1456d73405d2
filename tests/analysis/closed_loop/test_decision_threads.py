"""An LSTM closed loop on a loaded machine: every decision runs on one torch thread and the device watchdog never
trips (issue 16: with torch's default threads single decisions took seconds at load ~5 and tripped it)."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from analysis.models.artifacts import save_model
from analysis.models.data import load_material
from analysis.models.training import TrainSettings, train
from bench.transport import fin_sim_path
from tests.analysis.synthetic_dataset import write_synthetic_dataset

pytestmark = pytest.mark.skipif(not fin_sim_path().exists(), reason="fin-sim not built (make -C firmware host)")

CYCLES = 10
#: busy processes beside the loop: twice the cores of this machine (bounded: killed when the test ends)
BURNERS = 2 * (os.cpu_count() or 2)


@pytest.fixture(scope="module")
def lstm_models(tmp_path_factory: pytest.TempPathFactory) -> Path:
    data = load_material(write_synthetic_dataset(tmp_path_factory.mktemp("ds"), material="pdms-1-10", seed=5,
                                                 bins=20))
    model, report = train(data, "lstm", TrainSettings(seed=0, max_epochs=20, patience=20), progress=False)
    out = tmp_path_factory.mktemp("models")
    save_model(model, data, report, out)
    return out


def test_an_lstm_loop_in_real_time_beside_a_cpu_load_never_trips_the_watchdog(lstm_models: Path,
                                                                             tmp_path: Path) -> None:
    burn = [subprocess.Popen([sys.executable, "-c", "import time\nt = time.time() + 300\nwhile time.time() < t: pass"])
            for _ in range(BURNERS)]
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "bench", "closed-loop", "--device", "sim://pdms-1-10?seed=2&speed=1",
             "--models", str(lstm_models), "--family", "lstm", "--material", "pdms-1-10", "--mission", "speed:0.2",
             "--cycles", str(CYCLES), "--out", str(tmp_path / "out")],
            capture_output=True, text=True, timeout=240, stdin=subprocess.DEVNULL)
    finally:
        for p in burn:
            p.kill()
            p.wait()
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "WATCHDOG" not in proc.stdout + proc.stderr
    with open(tmp_path / "out" / "device_cycles.csv", newline="") as fh:
        assert len(list(csv.DictReader(fh))) == CYCLES


def test_the_decision_threads_are_set_for_torch() -> None:
    """decision_threads pins torch's intra-op threads (the default is one per core)."""
    code = ("import torch\nfrom analysis.inverse.threads import decision_threads\n"
            "torch.set_num_threads(2)\ndecision_threads(1)\nprint(torch.get_num_threads())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "1", out.stderr
