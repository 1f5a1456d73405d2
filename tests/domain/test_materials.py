"""The materials: one file each in firmware/sim/materials, read for their names, labels and order."""

from __future__ import annotations

from pathlib import Path

import pytest

from domain import materials


def test_the_three_fins_in_the_papers_order() -> None:
    assert materials.MATERIALS == ("rigid", "pdms-1-10", "pdms-1-20")
    assert [materials.label(m) for m in materials.MATERIALS] == ["rigid nylon", "PDMS 1:10", "PDMS 1:20"]
    assert materials.ordered(["pdms-1-20", "zz", "rigid"]) == ["rigid", "pdms-1-20", "zz"]


def test_a_new_material_is_a_new_file(tmp_path: Path) -> None:
    for src in materials.MATERIALS_DIR.glob("*.toml"):
        (tmp_path / src.name).write_text(src.read_text())
    text = (materials.MATERIALS_DIR / "pdms-1-20.toml").read_text()
    (tmp_path / "pdms-1-30.toml").write_text(text.replace("youngs_modulus_pa = 310e3", "youngs_modulus_pa = 150e3")
                                             .replace('label = "PDMS 1:20"', 'label = "PDMS 1:30"'))
    assert materials.names(tmp_path) == ("rigid", "pdms-1-10", "pdms-1-20", "pdms-1-30")


def test_an_unknown_material_is_refused_with_the_known_ones() -> None:
    assert materials.check("rigid") == "rigid"
    with pytest.raises(materials.MaterialError, match="unknown material 'steel'; known materials: rigid, pdms-1-10"):
        materials.check("steel")
