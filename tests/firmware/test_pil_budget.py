"""The Cortex-M4F budget (firmware/README.md, "Budget"): instructions per control step and per sample block, counted
by QEMU (-icount shift=0, read through SysTick in the PIL image), the stacks' high-water marks (painting), and the
CPU load they give at 168 MHz. Prints the table; asserts the targets the README states."""

from __future__ import annotations

import re
import subprocess
import time
from pathlib import Path

import pytest

from bench.session import Session
from bench.transport import TransportError, check_url
from domain.gait import Gait
from protocol.messages import Event, EventKind, TareResult

ROOT = Path(__file__).resolve().parents[2]
URL = "qemu://pdms-1-10?seed=1&budget=1"
CLOCK_HZ = 168e6
PERIOD_S = 1e-3
CPI = (1.0, 1.5)  #: cycles per instruction assumed on the board (QEMU counts instructions, not cycles)


def _budget_line() -> str:
    with Session.open(URL) as s:
        s.tare(100)
        while not isinstance((r := s.next(5.0)) and r.message, TareResult):
            assert r is not None
        s.set_gait(Gait(2.0, 35.0, 20.0, 0.0), cycles=4)
        s.start()
        while True:
            r = s.next(5.0)
            assert r is not None, "the image stopped answering"
            if isinstance(r.message, Event) and r.message.kind == EventKind.GAIT_DONE:
                break
        link = s.link
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            line = next((x for x in link.console if x.startswith("fin-pil: budget")), None)  # type: ignore[attr-defined]
            if line:
                return line
            time.sleep(0.05)
    raise AssertionError("no budget line from the image")


def _load(instr: float, cpi: float) -> float:
    return instr * cpi / CLOCK_HZ / PERIOD_S


def test_budget_table() -> None:
    proc = subprocess.run(["make", "-C", str(ROOT / "firmware"), "pil"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    try:
        check_url(URL)
    except TransportError as exc:
        pytest.fail(str(exc))
    line = _budget_line()
    stat = {k: tuple(int(x) for x in v.split("/")) for k, v in re.findall(r"(\w+)=([\d/]+)", line)}
    step_n, step_mean, step_max = stat["core_step"]
    block_n, block_mean, block_max = stat["core_block"]
    adc = stat["plant_adc"][1]
    plant_mean, plant_max = stat["plant_step"][1:]
    truth = stat["truth"][1]
    hw, reserved = stat["stack_hw"]
    hhw, hreserved = stat["handler_stack_hw"]
    per_block = step_n / max(block_n, 1) + 1  # control steps per SAMPLES block
    core_avg = (step_mean * (per_block - 1) + block_mean) / per_block
    pil_avg = core_avg + adc + plant_mean + truth
    rows = [
        ("control step (core, sample, no block)", step_mean, step_max),
        ("control step that queues a SAMPLES block", block_mean, block_max),
        ("core, mean over a block period", core_avg, None),
        ("plant sensor read (PIL only)", adc, stat["plant_adc"][2]),
        ("plant step, 1 ms (PIL only)", plant_mean, plant_max),
        ("core + plant + truth, mean per 1 ms", pil_avg, None),
    ]
    print(f"\n{line}\n")
    print(f"| what | instructions mean | max | load at 168 MHz, CPI {CPI[0]:g}-{CPI[1]:g} (mean) |")
    print("|---|---|---|---|")
    for name, mean, mx in rows:
        lo, hi = _load(mean, CPI[0]), _load(mean, CPI[1])
        print(f"| {name} | {mean:,.0f} | {'' if mx is None else f'{mx:,}'} | {lo:.1%} - {hi:.1%} |")
    print(f"| process stack high water | {hw} of {reserved} bytes ({hw / reserved:.0%}) | | |")
    print(f"| handler stack high water | {hhw} of {hreserved} bytes ({hhw / hreserved:.0%}) | | |")
    print(f"| UART bytes per block | {stat['tx_bytes'][0] / max(block_n, 1):,.0f} | | |")
    assert _load(step_max, CPI[1]) < 0.20, "a control step over 20 % of the period"
    assert _load(core_avg, CPI[1]) < 0.20, "the core over 20 % of the period on average"
    assert hw < reserved / 2 and hhw < hreserved / 2, "a stack over half its reservation"
