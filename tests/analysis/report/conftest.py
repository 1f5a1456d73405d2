"""Fixtures for the report tests: a small three-material dataset in the documented format (synthetic analytic fins)."""

from __future__ import annotations

import hashlib
import itertools
import json
from pathlib import Path

import pandas as pd
import pytest

from domain.gait import GAIT_COLUMNS
from domain.materials import MATERIALS
from tests.analysis.synthetic_dataset import write_synthetic_dataset

GRID = {"frequency_hz": (1.5, 2.0), "stroke_amplitude_deg": (0.0, 15.0, 32.5, 55.0),
        "pitch_amplitude_deg": (0.0, 15.0, 32.0, 55.0), "stroke_pitch_offset_deg": (-22.5, 0.0, 45.0),
        "direction": (0,)}


def small_gaits() -> pd.DataFrame:
    """96 commanded forward gaits: 2 frequencies x 4 strokes x 4 pitches x 3 offsets."""
    rows = list(itertools.product(*(GRID[c] for c in GAIT_COLUMNS)))
    return pd.DataFrame(rows, columns=list(GAIT_COLUMNS)).astype({"direction": "int8"})


def write_three_materials(out: Path, tmp: Path) -> Path:
    """One DATASET directory holding the three synthetic fins (each written by write_synthetic_dataset)."""
    parts = [write_synthetic_dataset(tmp / m, material=m, seed=i, directions=(0,), bins=8, gaits=small_gaits())
             for i, m in enumerate(MATERIALS)]
    out.mkdir(parents=True)
    sums = {}
    for name in ("gaits", "cycles", "histories"):
        pd.concat([pd.read_parquet(p / f"{name}.parquet") for p in parts], ignore_index=True).to_parquet(
            out / f"{name}.parquet", index=False)
        sums[name] = hashlib.sha256((out / f"{name}.parquet").read_bytes()).hexdigest()
    meta = json.loads((parts[0] / "meta.json").read_text())
    meta.update(tables=sums, synthetic={"materials": list(MATERIALS)})
    (out / "meta.json").write_text(json.dumps(meta, indent=1))
    return out


@pytest.fixture(scope="session")
def three_fin_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small DATASET with rigid, PDMS 1:10 and PDMS 1:20 (96 forward gaits each)."""
    base = tmp_path_factory.mktemp("report_dataset")
    return write_three_materials(base / "dataset", base / "parts")
