"""The fin materials: read from their one source, the simulated bench's material files (firmware/sim/materials).

Each `NAME.toml` there is one fin: its `label` (the name people read), its Young's modulus and the plant's
parameters. Adding a material is adding that file (docs/architecture.md, "Adding a material").
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import cache
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
MATERIALS_DIR = REPO / "firmware" / "sim" / "materials"


class MaterialError(ValueError):
    """An unknown material, or a material file that cannot be read; the message names the known ones."""


@dataclass(frozen=True)
class Material:
    """One fin material: its name (file stem), label and Young's modulus."""

    name: str
    label: str
    youngs_modulus_pa: float


@cache
def _load(materials_dir: Path = MATERIALS_DIR) -> tuple[Material, ...]:
    found = []
    for path in sorted(materials_dir.glob("*.toml")):
        try:
            doc = tomllib.loads(path.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise MaterialError(f"{path}: cannot read the material file ({exc}); fix or remove it") from exc
        found.append(Material(path.stem, str(doc.get("label", path.stem)), float(doc["youngs_modulus_pa"])))
    return tuple(sorted(found, key=lambda m: (-m.youngs_modulus_pa, m.name)))  # stiffest first: rigid, 1:10, 1:20


def materials(materials_dir: Path = MATERIALS_DIR) -> tuple[Material, ...]:
    """Every known material, stiffest first (the reports' order)."""
    return _load(materials_dir)


def names(materials_dir: Path = MATERIALS_DIR) -> tuple[str, ...]:
    """The material names, stiffest first: ('rigid', 'pdms-1-10', 'pdms-1-20')."""
    return tuple(m.name for m in materials(materials_dir))


def label(name: str) -> str:
    """A material's name for people ('PDMS 1:10' for pdms-1-10); an unknown name is returned as it is."""
    return next((m.label for m in materials() if m.name == name), name)


def ordered(present: object) -> list[str]:
    """The given material names in the known order (stiffest first), then any unknown ones sorted."""
    have = set(present)  # type: ignore[call-overload]
    known = names()
    return [m for m in known if m in have] + sorted(have - set(known))


def check(name: str, what: str = "material") -> str:
    """`name` if it is a known material, else MaterialError naming the known ones."""
    if name not in names():
        raise MaterialError(f"unknown {what} {name!r}; known materials: {', '.join(names())} "
                            f"(one file each in {MATERIALS_DIR})")
    return name


MATERIALS = names()
