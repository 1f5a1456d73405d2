"""Generates the Python message codec (protocol/messages.py) from the protocol definition."""

from __future__ import annotations

from protocol.spec import Definition, Enum, Field, Message, Struct

_NP_TYPES = {
    "u8": "u1", "u16": "<u2", "u32": "<u4", "u64": "<u8",
    "i8": "i1", "i16": "<i2", "i32": "<i4", "f32": "<f4",
}


def class_name(name: str) -> str:
    """SET_GAIT -> SetGait, sample -> Sample."""
    return "".join(part.capitalize() for part in name.lower().split("_"))


def _enum_code(e: Enum) -> list[str]:
    base = "enum.IntFlag" if e.bitmask else "enum.IntEnum"
    lines = [f"class {class_name(e.name)}({base}):", f'    """{e.doc}"""', ""]
    lines += [f"    {k} = {v}" for k, v in e.values.items()]
    return lines + ["", ""]


def _dtype_code(s: Struct) -> list[str]:
    items = ", ".join(f'("{f.name}", "{_NP_TYPES[f.type]}")' for f in s.fields)
    return [f"{s.name.upper()}_DTYPE = np.dtype([{items}])", f'"""{s.doc}"""', "", ""]


def _py_type(f: Field) -> str:
    if f.is_string:
        return "str"
    return "float" if f.type == "f32" else "int"


def _default(f: Field) -> str:
    if f.is_string:
        return '""'
    return "0.0" if f.type == "f32" else "0"


def _pack_arg(f: Field) -> str:
    if f.is_string:
        return f"_pack_str(self.{f.name}, {f.size})"
    return f"self.{f.name}"


def _unpack_arg(f: Field, i: int) -> str:
    return f"_unpack_str(v[{i}])" if f.is_string else f"v[{i}]"


def _message_code(m: Message) -> list[str]:
    cls = class_name(m.name)
    fixed = [f for f in m.fields if f.name != m.count_field]
    fmt = "<" + "".join(f.struct_char for f in m.fields)
    eq = ", eq=False" if m.repeated else ""
    lines = [
        f"@dataclass(frozen=True{eq})",
        f"class {cls}:",
        f'    """{m.doc}"""',
        "",
        f"    TYPE: ClassVar[int] = {m.id:#04x}",
        f'    NAME: ClassVar[str] = "{m.name}"',
        f'    DIRECTION: ClassVar[str] = "{m.direction}"',
        f'    _STRUCT: ClassVar[struct.Struct] = struct.Struct("{fmt}")',
    ]
    lines += [f"    {f.name}: {_py_type(f)} = {_default(f)}" for f in fixed]
    if m.repeated:
        dt = f"{m.repeated.name.upper()}_DTYPE"
        lines += [
            f"    {m.repeated.name}s: np.ndarray = field(default_factory=lambda: np.zeros(0, {dt}))",
            f"    MAX_COUNT: ClassVar[int] = {m.max_count}",
        ]
    lines += ["", "    def encode(self) -> bytes:", '        """Payload bytes of this message."""']
    args = []
    for f in m.fields:
        args.append("len(items)" if f.name == m.count_field else _pack_arg(f))
    if m.repeated:
        dt = f"{m.repeated.name.upper()}_DTYPE"
        lines += [
            f"        items = np.ascontiguousarray(self.{m.repeated.name}s, dtype={dt})",
            "        if len(items) > self.MAX_COUNT:",
            f'            raise PayloadError(f"{m.name}: {{len(items)}} items exceed {{self.MAX_COUNT}}")',
            f"        return _pack(self._STRUCT, {', '.join(args)}) + items.tobytes()",
        ]
    else:
        lines.append(f"        return _pack(self._STRUCT{''.join(', ' + a for a in args)})")
    lines += [
        "",
        "    @classmethod",
        f"    def decode(cls, payload: bytes) -> {cls}:",
        '        """Parse payload bytes; raise PayloadError on a length mismatch."""',
    ]
    if m.repeated:
        dt = f"{m.repeated.name.upper()}_DTYPE"
        ci = [f.name for f in m.fields].index(m.count_field)
        lines += [
            "        n = cls._STRUCT.size",
            "        if len(payload) < n:",
            f'            raise PayloadError(f"{m.name}: payload {{len(payload)}} bytes, need at least {{n}}")',
            "        v = cls._STRUCT.unpack_from(payload)",
            f"        count = v[{ci}]",
            f"        if count > cls.MAX_COUNT or len(payload) != n + count * {dt}.itemsize:",
            f'            raise PayloadError(f"{m.name}: payload {{len(payload)}} bytes for {{count}} items")',
            f"        items = np.frombuffer(payload, {dt}, count, n).copy()",
        ]
        kw = [f"{f.name}={_unpack_arg(f, i)}" for i, f in enumerate(m.fields) if f.name != m.count_field]
        kw.append(f"{m.repeated.name}s=items")
        lines.append(f"        return cls({', '.join(kw)})")
    else:
        lines += [
            "        if len(payload) != cls._STRUCT.size:",
            f'            raise PayloadError(f"{m.name}: payload {{len(payload)}} bytes, '
            f'expected {{cls._STRUCT.size}}")',
        ]
        if m.fields:
            lines.append("        v = cls._STRUCT.unpack(payload)")
            lines.append(f"        return cls({', '.join(_unpack_arg(f, i) for i, f in enumerate(m.fields))})")
        else:
            lines.append("        return cls()")
    lines += [
        "",
        "    def to_dict(self) -> dict[str, Any]:",
        '        """JSON-ready fields (repeated items as a list of dicts)."""',
        f"        d: dict[str, Any] = {{{', '.join(repr(f.name) + ': self.' + f.name for f in fixed)}}}",
    ]
    if m.repeated:
        r = m.repeated.name
        lines += [
            f'        d["{m.count_field}"] = len(self.{r}s)',
            f'        d["{r}s"] = [{{k: _scalar(row[k]) for k in {r.upper()}_DTYPE.names}} for row in self.{r}s]',
        ]
    lines += ["        return d", ""]
    lines += [
        "    @classmethod",
        f"    def from_dict(cls, d: dict[str, Any]) -> {cls}:",
        '        """Inverse of to_dict; unknown keys are an error."""',
    ]
    if m.repeated:
        r = m.repeated.name
        lines += [
            f'        rows = d.get("{r}s", [])',
            f"        items = np.array([tuple(row[k] for k in {r.upper()}_DTYPE.names) for row in rows], "
            f"dtype={r.upper()}_DTYPE)",
            f'        rest = {{k: v for k, v in d.items() if k not in ("{r}s", "{m.count_field}")}}',
            f"        return cls(**rest, {r}s=items)",
        ]
    else:
        lines.append("        return cls(**d)")
    if m.repeated:
        r = m.repeated.name
        names = [f.name for f in fixed]
        lines += [
            "",
            "    def __eq__(self, other: object) -> bool:",
            f"        if not isinstance(other, {cls}):",
            "            return NotImplemented",
            f"        same = all(getattr(self, k) == getattr(other, k) for k in {tuple(names)!r})",
            f"        return same and np.array_equal(self.{r}s, other.{r}s)",
            "",
            "    __hash__ = None  # type: ignore[assignment]",
        ]
    return lines + ["", ""]


_HEADER = '''"""GENERATED by `python -m protocol.codegen` from protocol/definition.toml. Do not edit."""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

PROTOCOL_NAME = "{name}"
PROTOCOL_MAJOR = {major}
PROTOCOL_MINOR = {minor}
MAX_PAYLOAD = {max_payload}
HEADER_SIZE = {header_size}
CRC_SIZE = {crc_size}
MAX_FRAME = {max_frame}
MAX_ENCODED = {max_encoded}


class PayloadError(ValueError):
    """A payload does not match its message's layout."""


_CANONICAL_NAN = float("nan")  # packs as binary32 0x7FC00000


def _pack(s: struct.Struct, *values: Any) -> bytes:
    # f32 NaN: encoded as the canonical quiet NaN 0x7FC00000, whatever its payload was (definition.toml)
    values = tuple(_CANONICAL_NAN if isinstance(v, float) and v != v else v for v in values)
    try:
        return s.pack(*values)
    except struct.error as exc:
        raise PayloadError(str(exc)) from None


def _pack_str(value: str, size: int) -> bytes:
    raw = value.encode("utf-8")
    if len(raw) > size:
        raise PayloadError(f"string {{value!r}} longer than {{size}} bytes")
    return raw.ljust(size, b"\\0")


def _unpack_str(raw: bytes) -> str:
    # the text is the bytes before the first NUL; not UTF-8 makes the payload malformed (definition.toml)
    text = raw.split(b"\\0", 1)[0]
    try:
        return text.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PayloadError(f"string field is not UTF-8 (byte {{exc.start}})") from None


def _scalar(value: Any) -> Any:
    return value.item() if hasattr(value, "item") else value


'''


def generate(defn: Definition) -> str:
    """Return the text of protocol/messages.py."""
    out = [
        _HEADER.format(
            name=defn.name, major=defn.major, minor=defn.minor, max_payload=defn.max_payload,
            header_size=defn.header_size, crc_size=defn.crc_size, max_frame=defn.max_frame,
            max_encoded=defn.max_encoded,
        )
    ]
    lines: list[str] = []
    for e in defn.enums.values():
        lines += _enum_code(e)
    for s in defn.structs.values():
        lines += _dtype_code(s)
    for m in defn.messages.values():
        lines += _message_code(m)
    names = ", ".join(class_name(m.name) for m in defn.messages.values())
    lines.append(f"MESSAGE_CLASSES: tuple[type, ...] = ({names},)")
    lines.append("BY_TYPE: dict[int, type] = {cls.TYPE: cls for cls in MESSAGE_CLASSES}")
    lines.append("BY_NAME: dict[str, type] = {cls.NAME: cls for cls in MESSAGE_CLASSES}")
    limits = {
        (m.name, f.name): (f.min, f.max)
        for m in defn.messages.values() for f in m.fields if f.min is not None or f.max is not None
    }
    lines.append("")
    lines.append("#: (message, field) -> (min, max): the limits the device enforces (NACK OUT_OF_RANGE).")
    lines.append("LIMITS: dict[tuple[str, str], tuple[float | None, float | None]] = {")
    lines += [f"    {k!r}: {v!r}," for k, v in limits.items()]
    lines.append("}")
    return out[0] + "\n".join(lines) + "\n"
