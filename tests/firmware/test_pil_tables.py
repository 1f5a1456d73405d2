"""The PIL image's generated material tables are current, and they hold exactly what fin-sim reads from the files."""

from __future__ import annotations

import re
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "firmware" / "sim"
TABLE = SIM / "generated" / "fin_material_table.c"


def test_committed_tables_are_current() -> None:
    proc = subprocess.run([sys.executable, str(SIM / "codegen.py"), "--check"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr


def test_every_material_file_and_key_is_in_the_table() -> None:
    text = TABLE.read_text()
    names = re.findall(r'^    \{"([\w-]+)",$', text, flags=re.M)
    assert names == sorted(p.stem for p in (SIM / "materials").glob("*.toml"))
    rows = text.split('    {"')[1:]
    sensors = tomllib.loads((SIM / "sensors.toml").read_text())
    for name, row in zip(names, rows, strict=True):
        doc = tomllib.loads((SIM / "materials" / f"{name}.toml").read_text())
        values = {k: float(v) for k, v in re.findall(r"\.(\w+) = ([-+0-9.e]+)", row)}
        expect = {k: float(v) for k, v in {**doc, **sensors}.items() if k != "label"}
        assert values == expect, name  # the very doubles tomllib (and strtod in fin-sim) read


def test_a_file_the_loader_refuses_is_refused_by_the_generator(tmp_path: Path) -> None:
    sys.path.insert(0, str(SIM))
    try:
        import codegen  # type: ignore[import-not-found]
    finally:
        sys.path.remove(str(SIM))
    bad = tmp_path / "bad.toml"
    bad.write_text((SIM / "materials" / "rigid.toml").read_text().replace("k3d =", "k3d_typo ="))
    keys = codegen.param_keys("FIN_MATERIAL_KEYS")
    try:
        codegen.read_params(bad, keys)
    except codegen.TableError as exc:
        assert "unknown key 'k3d_typo'" in str(exc)
    else:
        raise AssertionError("a misspelt key was accepted")
