"""The report's inputs: the dataset's gaits with the figure of merit, its checksum and settings, and optional models."""

from __future__ import annotations

import importlib.metadata
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from analysis.dataset import DatasetError, dataset_checksum, read_meta, read_table
from analysis.fom import add_fom_columns, r_tip_from
from domain import materials

#: the report's materials in display order; any other material in a dataset follows, sorted
material_label = materials.label  #: a material's name for people (PDMS 1:10 for pdms-1-10)


def ordered_materials(present: list[str] | pd.Series) -> list[str]:
    """Materials in the report's order: the known ones stiffest first (rigid, PDMS 1:10, PDMS 1:20), then any other
    sorted."""
    return materials.ordered(present)


def software_version() -> str:
    """The installed finbench version."""
    try:
        return importlib.metadata.version("finbench")
    except importlib.metadata.PackageNotFoundError:
        from bench import __version__

        return __version__


@dataclass
class ReportInputs:
    """Everything the report is computed from, and what it states about its inputs so two reports compare."""

    dataset: Path
    checksum: str
    meta: dict[str, Any]
    gaits: pd.DataFrame  # every gait with the figure-of-merit columns of analysis.fom.add_fom_columns
    r_tip_m: float
    r_tip_source: str
    frequency_hz: float
    offset_deg: float
    grid: pd.DataFrame | None = None  # dense model predictions (analysis.report.grid), when --models
    grid_source: str = ""
    evaluation: pd.DataFrame | None = None  # the forward-model table (analysis.models.evaluate)
    cards: list[dict[str, Any]] = field(default_factory=list)
    models: Path | None = None
    family: str | None = None
    #: measured vs predicted per gait of the test split and holdout, with the 90 % interval (analysis.report.models)
    parity: pd.DataFrame | None = None
    #: one line per contour model: its validity domain (or why it has none)
    domain_notes: list[str] = field(default_factory=list)

    @property
    def materials(self) -> list[str]:
        """Materials of the dataset, in the report's order."""
        return ordered_materials(self.gaits["material"])

    @property
    def forward(self) -> pd.DataFrame:
        """Forward gaits only (direction 0): the contours and the efficiency conclusions use these."""
        return self.gaits[self.gaits["direction"] == 0]

    def settings(self) -> dict[str, Any]:
        """The settings and inputs a reader needs to compare two reports."""
        return {
            "dataset": str(self.dataset),
            "dataset checksum (sha256)": self.checksum,
            "dataset software version": self.meta.get("software_version", "?"),
            "extraction settings": json.dumps(self.meta.get("settings", {}), sort_keys=True, default=str),
            "report software version": software_version(),
            "gaits": f"{len(self.gaits)} ({int((self.gaits.direction == 0).sum())} forward)",
            "contour frequency (Hz)": f"{self.frequency_hz:g}",
            "contour stroke-pitch offset (deg)": f"{self.offset_deg:g}",
            "r_tip (m)": f"{self.r_tip_m:g} from {self.r_tip_source}",
            "tip speed v (Eq. fom4)": "measured stroke amplitude (commanded beside it)",
            "models": f"{self.models} ({self.family})" if self.models else "none: contours from the measured table",
            "contour source": self.grid_source or "measured table (tricontourf over the measured gaits)",
        }


def load_inputs(dataset: Path | str, frequency_hz: float = 2.0, offset_deg: float = 0.0,
                r_tip_m: float | None = None) -> ReportInputs:
    """Read a dataset's gaits and meta, add the figure of merit (measured amplitude; commanded beside it)."""
    dataset = Path(dataset)
    meta = read_meta(dataset)
    gaits = read_table(dataset, "gaits")
    if gaits.empty:
        raise DatasetError(f"{dataset}/gaits.parquet: no gaits; re-run `finbench extract` on a finished campaign")
    r_tip, source = r_tip_from(meta, gaits, r_tip_m)
    gaits = add_fom_columns(gaits, r_tip)
    usable = (gaits.direction == 0) & (gaits.power_w > 0) & gaits["figure_of_merit_tip"].notna()
    if not usable.any():  # every conclusion ranks forward gaits by their figure of merit
        raise DatasetError(f"{dataset}: none of its {len(gaits)} gait(s) is a forward gait with a figure of merit "
                           "(measured power > 0; empty or damaged recordings give none, backward gaits have none): "
                           "nothing to report; extract a campaign with forward gaits recorded whole")
    return ReportInputs(dataset=dataset, checksum=dataset_checksum(dataset), meta=meta, gaits=gaits,
                        r_tip_m=r_tip, r_tip_source=source, frequency_hz=frequency_hz, offset_deg=offset_deg)
