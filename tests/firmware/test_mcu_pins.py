"""The MCU port's ADC channel table is the pin map of firmware/README.md, and no pin there has two jobs."""

from __future__ import annotations

import re
from pathlib import Path

from domain.channels import FIELDS

ROOT = Path(__file__).resolve().parents[2]
PORT = ROOT / "firmware" / "port" / "mcu" / "mcu_port.c"
README = ROOT / "firmware" / "README.md"
SIGNALS = {"stroke pot": "STROKE_POT", "pitch pot": "PITCH_POT", "load cell X (thrust)": "LOAD_X",
           "load cell Y (lift)": "LOAD_Y", "load cell Z (side)": "LOAD_Z", "supply divider": "SUPPLY",
           "stroke bridge current": "STROKE_CURRENT", "pitch bridge current": "PITCH_CURRENT"}


def _readme_rows() -> list[tuple[str, str, str]]:
    text = README.read_text()
    table = text[text.index("## Pin map"):].split("\n## ")[0]
    return [tuple(c.strip() for c in line.strip("|").split("|")) for line in table.splitlines()
            if line.startswith("| ") and not line.startswith("| signal")]  # type: ignore[misc]


def test_adc_table_matches_the_readme_pin_map() -> None:
    code = {ch: (f"P{port}{pin}", f"ADC1_IN{adc}") for ch, port, pin, adc in
            re.findall(r"\[FIN_PORT_ADC_(\w+)\] = \{GPIO([A-C])_BASE, (\d+), (\d+)\}", PORT.read_text())}
    readme = {SIGNALS[s]: (pin, periph) for s, pin, periph in _readme_rows() if periph.startswith("ADC1_IN")}
    assert code == readme
    assert set(code) == {f.upper() for f in FIELDS}  # every sensor channel has its input


def test_no_pin_has_two_jobs() -> None:
    pins = [p.strip() for _, cell, _ in _readme_rows() for p in cell.split(",")]
    assert len(pins) == len(set(pins)), pins
    assert "PA2" in pins and "PA3" in pins  # USART2 keeps its pins; no ADC input sits there
