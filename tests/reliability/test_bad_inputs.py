"""Bad inputs to every command that reads a file: one-line error, non-zero exit, nothing existing overwritten."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from helpers import finbench

BAD_TOML = {
    "malformed": "[campaign\nmaterial = ",
    "wrong type": "[campaign]\nmaterial = 3\nfin_id = 1\noperator = []\ndevice = 5\n",
    "unknown material": "[campaign]\nmaterial = \"steel\"\nfin_id = \"f\"\noperator = \"o\"\ndevice = \"sim://steel\"\n",
}


#: found by this test, not yet fixed (owned by the analysis engineer): they must keep failing until fixed, then leave
#: this list (the test fails when a known bug no longer reproduces, so the list cannot go stale)
KNOWN_BUGS: dict[tuple[str, str], str] = {
}


def _foreign_mcap(path: Path) -> None:
    from mcap.writer import Writer

    with path.open("wb") as f:
        w = Writer(f)
        w.start(profile="", library="another-tool")
        schema = w.register_schema(name="Foo", encoding="jsonschema", data=b"{}")
        channel = w.register_channel(topic="/foo", message_encoding="json", schema_id=schema)
        w.add_message(channel, log_time=1, data=json.dumps({"x": 1}).encode(), publish_time=1)
        w.finish()


def _files(tmp: Path) -> dict[str, Path]:
    files = {}
    for name, text in BAD_TOML.items():
        files[f"toml {name}"] = tmp / f"{name.replace(' ', '_')}.toml"
        files[f"toml {name}"].write_text(text)
    (tmp / "empty.mcap").write_bytes(b"")
    files["empty MCAP"] = tmp / "empty.mcap"
    (tmp / "trunc.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 100)
    files["truncated MCAP"] = tmp / "trunc.mcap"
    _foreign_mcap(tmp / "foreign.mcap")
    files["MCAP from another tool"] = tmp / "foreign.mcap"
    ds = tmp / "dataset_missing_columns"
    ds.mkdir()
    (ds / "meta.json").write_text(json.dumps({"format_version": 1}))
    import pandas as pd

    pd.DataFrame({"gait_id": ["g0"]}).to_parquet(ds / "gaits.parquet")
    files["dataset with missing columns"] = ds
    models = tmp / "models" / "rigid"
    models.mkdir(parents=True)
    (models / "linear.json").write_text("{\"card\": \"not a model card\"}")
    (models / "linear.pt").write_bytes(b"corrupted weights")
    files["model with a wrong card"] = tmp / "models"
    return files


def _digest(root: Path) -> dict[str, tuple[str, int]]:
    return {str(p.relative_to(root)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(root.rglob("*")) if p.is_file() and "pytest" not in p.name}


def test_every_file_command_refuses_bad_inputs(tmp_path: Path, figures: dict[str, Any]) -> None:
    f = _files(tmp_path)
    existing = tmp_path / "existing"
    existing.mkdir()
    (existing / "keep.txt").write_text("do not overwrite")
    cases: list[tuple[str, list[str]]] = []
    kinds: dict[int, str] = {}
    for name in BAD_TOML:
        toml = str(f[f"toml {name}"])
        cases += [("run", ["run", toml, "--out", "existing", "--yes"]), ("campaign check", ["campaign", "check", toml])]
    for name in ("empty MCAP", "truncated MCAP", "MCAP from another tool"):
        mcap = str(f[name])
        kinds.update({len(cases) + k: name for k in range(6)})
        cases += [("view", ["view", mcap, "--save", "existing/out.rrd"]),
                  ("extract", ["extract", mcap, "-o", "existing"]), ("replay", ["replay", mcap]),
                  ("can-export", ["can-export", mcap, "existing/keep.txt"]),
                  ("status", ["status", mcap]), ("resume", ["resume", str(tmp_path), "--yes"])]
    ds, models = str(f["dataset with missing columns"]), str(f["model with a wrong card"])
    kinds.update({len(cases) + k: "dataset with missing columns" for k in range(7)})
    cases += [("dataset show", ["dataset", "show", ds]), ("train", ["train", ds, "-o", "existing"]),
              ("evaluate", ["evaluate", ds, "--models", models]),
              ("interpolate", ["interpolate", "--models", models, "-o", "existing/keep.txt"]),
              ("inverse", ["inverse", "--models", models, "--thrust", "0.1"]),
              ("closed-loop", ["closed-loop", "--models", models, "--out", "existing"]),
              ("report", ["report", ds, "--models", models, "-o", "existing"]),
              ("decode", ["decode", str(tmp_path / "missing.bin")])]
    before = _digest(existing)
    problems, known = [], []
    for i, (command, args) in enumerate(cases):
        r = finbench(*args, cwd=tmp_path, timeout=120)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip() and not ln.startswith(("Usage:", "Try "))]
        bad = r.returncode == 0 or "Traceback" in r.stderr or not lines
        if (command, kinds.get(i, "")) in KNOWN_BUGS:
            known.append((command, kinds[i], bad))
        elif bad:
            problems.append(f"{command} {args[1:]}: exit {r.returncode}: {r.stderr.strip()[-300:]}")
        if _digest(existing) != before:
            problems.append(f"{command}: overwrote a file in existing/")
            before = _digest(existing)
    figures["bad_inputs"] = {"tried": len(cases), "commands": len({c for c, _ in cases}),
                             "ok": len(cases) - len(problems) - len(known), "untouched": "yes" if not any(
                                 "overwrote" in p for p in problems) else "no"}
    assert not problems, "\n".join(problems)
    assert all(bad for _, _, bad in known), f"a known bug no longer reproduces; remove it from KNOWN_BUGS: {known}"
