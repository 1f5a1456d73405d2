"""Loads and validates protocol/definition.toml into plain data classes used by the code generators."""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

DEFINITION_PATH = Path(__file__).with_name("definition.toml")

#: wire type -> (struct format character, size in bytes, C type)
SCALAR_TYPES: dict[str, tuple[str, int, str]] = {
    "u8": ("B", 1, "uint8_t"),
    "u16": ("H", 2, "uint16_t"),
    "u32": ("I", 4, "uint32_t"),
    "u64": ("Q", 8, "uint64_t"),
    "i8": ("b", 1, "int8_t"),
    "i16": ("h", 2, "int16_t"),
    "i32": ("i", 4, "int32_t"),
    "f32": ("f", 4, "float"),
}
_STR_TYPE = re.compile(r"^str(\d+)$")


class DefinitionError(ValueError):
    """The protocol definition file is malformed."""


@dataclass(frozen=True)
class Field:
    """One field of a message or struct."""

    name: str
    type: str
    unit: str = ""
    doc: str = ""
    enum: str = ""
    min: float | None = None
    max: float | None = None

    @property
    def is_string(self) -> bool:
        """True for fixed-size NUL-padded strings (strN)."""
        return _STR_TYPE.match(self.type) is not None

    @property
    def size(self) -> int:
        """Encoded size in bytes."""
        m = _STR_TYPE.match(self.type)
        return int(m.group(1)) if m else SCALAR_TYPES[self.type][1]

    @property
    def struct_char(self) -> str:
        """The struct module format for this field."""
        return f"{self.size}s" if self.is_string else SCALAR_TYPES[self.type][0]


@dataclass(frozen=True)
class Struct:
    """A repeated element inside a message (e.g. one sample)."""

    name: str
    doc: str
    fields: tuple[Field, ...]

    @property
    def size(self) -> int:
        """Encoded size of one element."""
        return sum(f.size for f in self.fields)


@dataclass(frozen=True)
class Message:
    """One message type."""

    name: str
    id: int
    direction: str
    doc: str
    fields: tuple[Field, ...]
    repeated: Struct | None = None
    count_field: str = ""
    max_count: int = 0

    @property
    def fixed_size(self) -> int:
        """Size of the fixed part of the payload."""
        return sum(f.size for f in self.fields)

    @property
    def max_size(self) -> int:
        """Largest payload this message can have."""
        extra = self.repeated.size * self.max_count if self.repeated else 0
        return self.fixed_size + extra


@dataclass(frozen=True)
class Enum:
    """A named set of integer values (or bits)."""

    name: str
    doc: str
    values: dict[str, int]
    bitmask: bool = False


@dataclass(frozen=True)
class Definition:
    """The whole protocol."""

    name: str
    major: int
    minor: int
    max_payload: int
    header_size: int
    crc_size: int
    enums: dict[str, Enum] = field(default_factory=dict)
    structs: dict[str, Struct] = field(default_factory=dict)
    messages: dict[str, Message] = field(default_factory=dict)

    @property
    def max_frame(self) -> int:
        """Largest unencoded frame: header + payload + CRC."""
        return self.header_size + self.max_payload + self.crc_size

    @property
    def max_encoded(self) -> int:
        """Largest COBS-encoded frame including the 0x00 delimiter."""
        n = self.max_frame
        return n + (n + 253) // 254 + 1


def _fields(raw: list[dict], where: str, enums: dict[str, Enum]) -> tuple[Field, ...]:
    out = []
    seen = set()
    for item in raw:
        try:
            f = Field(**item)
        except TypeError as exc:
            raise DefinitionError(f"{where}: bad field {item!r}: {exc}") from None
        if f.type not in SCALAR_TYPES and not f.is_string:
            raise DefinitionError(f"{where}.{f.name}: unknown type {f.type!r}")
        if f.enum and f.enum not in enums:
            raise DefinitionError(f"{where}.{f.name}: unknown enum {f.enum!r}")
        if f.name in seen:
            raise DefinitionError(f"{where}: duplicate field {f.name!r}")
        seen.add(f.name)
        out.append(f)
    return tuple(out)


def load(path: Path = DEFINITION_PATH) -> Definition:
    """Read and check the definition file; raise DefinitionError naming the problem."""
    raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    p = raw["protocol"]
    enums = {
        name: Enum(name, e.get("doc", ""), dict(e["values"]), bool(e.get("bitmask", False)))
        for name, e in raw.get("enums", {}).items()
    }
    structs = {
        name: Struct(name, s.get("doc", ""), _fields(s["fields"], f"structs.{name}", enums))
        for name, s in raw.get("structs", {}).items()
    }
    messages: dict[str, Message] = {}
    ids: dict[int, str] = {}
    for name, m in raw["messages"].items():
        rep = m.get("repeated")
        if rep is not None and rep not in structs:
            raise DefinitionError(f"messages.{name}: unknown repeated struct {rep!r}")
        msg = Message(
            name=name,
            id=int(m["id"]),
            direction=m["dir"],
            doc=m.get("doc", ""),
            fields=_fields(m.get("fields", []), f"messages.{name}", enums),
            repeated=structs[rep] if rep else None,
            count_field=m.get("count_field", ""),
            max_count=int(m.get("max_count", 0)),
        )
        if msg.id in ids:
            raise DefinitionError(f"messages.{name}: id {msg.id:#x} already used by {ids[msg.id]}")
        if msg.direction not in ("host", "device"):
            raise DefinitionError(f"messages.{name}: dir must be 'host' or 'device'")
        if msg.repeated and msg.count_field not in {f.name for f in msg.fields}:
            raise DefinitionError(f"messages.{name}: count_field {msg.count_field!r} is not a field")
        if msg.max_size > int(p["max_payload"]):
            raise DefinitionError(f"messages.{name}: max size {msg.max_size} exceeds max_payload")
        ids[msg.id] = name
        messages[name] = msg
    return Definition(
        name=p["name"],
        major=int(p["major"]),
        minor=int(p["minor"]),
        max_payload=int(p["max_payload"]),
        header_size=int(p["header_size"]),
        crc_size=int(p["crc_size"]),
        enums=enums,
        structs=structs,
        messages=messages,
    )
