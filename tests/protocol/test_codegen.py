"""The committed generated codecs match the definition, and definition mistakes are reported by name."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from protocol import codegen
from protocol.spec import DEFINITION_PATH, DefinitionError, load

ROOT = Path(__file__).resolve().parents[2]

_HEAD = """
[protocol]
name = "t"
major = 1
minor = 0
max_payload = 64
header_size = 4
crc_size = 4
crc = "crc32-ieee"

[enums.state]
values = { IDLE = 0 }
"""


def _write(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "definition.toml"
    path.write_text(_HEAD + body, encoding="utf-8")
    return path


@pytest.mark.parametrize("path", sorted(codegen.targets(), key=str), ids=lambda p: str(Path(p).relative_to(ROOT)))
def test_committed_file_is_current(path: Path) -> None:
    """Each generated file equals what the generator writes now (rerun `python -m protocol.codegen` if not)."""
    text = codegen.targets()[path](load())
    assert path.exists(), f"{path} is missing: run python -m protocol.codegen"
    assert path.read_text(encoding="utf-8") == text, f"{path} is stale: run python -m protocol.codegen"


def test_c_targets_are_registered() -> None:
    """The C header, source and JSON helper are among the targets, each opening with a GENERATED line."""
    rel = {str(Path(p).relative_to(ROOT)) for p in codegen.targets()}
    for want in ("firmware/core/generated/fin_messages.h", "firmware/core/generated/fin_messages.c",
                 "firmware/tests/generated/fin_messages_json.c", "docs/protocol_messages.md"):
        assert want in rel
    for path, fn in codegen.targets().items():
        first = fn(load()).splitlines()[0]
        assert "GENERATED" in first and "protocol/definition.toml" in first, path


def test_check_mode_passes() -> None:
    """`python -m protocol.codegen --check` exits 0 on the committed tree."""
    out = subprocess.run([sys.executable, "-m", "protocol.codegen", "--check"], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr


def test_definition_loads() -> None:
    """The real definition loads and its C constants agree with it."""
    defn = load(DEFINITION_PATH)
    header = codegen.targets()[ROOT / "firmware/core/generated/fin_messages.h"](defn)
    assert f"#define FIN_MAX_ENCODED {defn.max_encoded}" in header
    assert f"#define FIN_PROTOCOL_MAJOR {defn.major}" in header
    for e in defn.enums.values():  # a bitmask enum also gets its every-bit mask (FIN_CHANNEL_ALL: all channels on)
        mask = 0
        for v in e.values.values():
            mask |= v
        assert (f"#define FIN_{e.name.upper()}_ALL 0x{mask:X}u " in header) == e.bitmask, e.name
    assert "#define FIN_CHANNEL_ALL 0xFFu " in header


@pytest.mark.parametrize(
    ("body", "needle"),
    [
        ("""
[messages.A]
id = 1
dir = "host"
fields = []
[messages.B]
id = 1
dir = "host"
fields = []
""", "messages.B: id 0x1 already used by A"),
        ("""
[messages.A]
id = 1
dir = "host"
fields = [{ name = "x", type = "u12" }]
""", "unknown type 'u12'"),
        ("""
[messages.A]
id = 1
dir = "host"
fields = [{ name = "x", type = "u8", enum = "colour" }]
""", "unknown enum 'colour'"),
        ("""
[messages.A]
id = 1
dir = "host"
fields = [{ name = "x", type = "u8" }, { name = "x", type = "u16" }]
""", "duplicate field 'x'"),
        ("""
[messages.A]
id = 1
dir = "sideways"
fields = []
""", "dir must be"),
        ("""
[messages.A]
id = 1
dir = "device"
fields = [{ name = "n", type = "u8" }]
repeated = "nothing"
count_field = "n"
max_count = 2
""", "unknown repeated struct 'nothing'"),
        ("""
[structs.item]
fields = [{ name = "v", type = "u32" }]
[messages.A]
id = 1
dir = "device"
fields = [{ name = "n", type = "u8" }]
repeated = "item"
count_field = "m"
max_count = 2
""", "count_field 'm' is not a field"),
        ("""
[structs.item]
fields = [{ name = "v", type = "u32" }]
[messages.A]
id = 1
dir = "device"
fields = [{ name = "n", type = "u8" }]
repeated = "item"
count_field = "n"
max_count = 100
""", "exceeds max_payload"),
    ],
    ids=["duplicate_id", "unknown_type", "unknown_enum", "duplicate_field", "bad_dir", "unknown_struct",
         "bad_count_field", "too_big"],
)
def test_definition_errors_name_the_problem(tmp_path: Path, body: str, needle: str) -> None:
    """A broken definition raises DefinitionError whose message names the message, field and problem."""
    with pytest.raises(DefinitionError) as err:
        load(_write(tmp_path, body))
    assert needle in str(err.value)
    assert "messages." in str(err.value)


def test_generators_run_on_a_small_definition(tmp_path: Path) -> None:
    """Every generator handles a minimal definition (one empty message) without special cases."""
    defn = load(_write(tmp_path, """
[messages.PING]
id = 1
dir = "host"
fields = []
"""))
    for fn in codegen.targets().values():
        assert fn(defn)
