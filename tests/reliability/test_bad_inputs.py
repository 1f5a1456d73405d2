"""Bad inputs to every command that reads a file: one-line error, non-zero exit, nothing existing overwritten."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

from conftest import PROFILE
from helpers import finbench

from tests.analysis.synthetic_dataset import write_synthetic_dataset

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


# ------------------------------------------------------------------------------------------- issue 20, item 8

GOOD = """\
[campaign]
material = "rigid"
fin_id = "fin-bad"
operator = "reliability"
device = "sim://rigid?seed=1&speed=max"
[gait]
cycles = 2
rest_s = 0.1
settle_s = 0.1
[grid]
frequency_hz = [2.0]
stroke_amplitude_deg = [15, 25]
pitch_amplitude_deg = [15]
stroke_pitch_offset_deg = [0]
"""


def _variant(tmp: Path, name: str, text: str | bytes) -> str:
    path = tmp / f"{name}.toml"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path.name


def _with(section: str, lines: str) -> str:
    return GOOD.replace("[grid]", f"[{section}]\n{lines}\n[grid]") if section not in GOOD else \
        GOOD.replace(f"[{section}]\n", f"[{section}]\n{lines}\n")


def _campaign_cases(tmp: Path) -> list[tuple[str, str, list[str], str | None]]:
    """(category, command, args, output path that must not appear) for bad campaign files and device URLs."""
    (tmp / "caldir").mkdir()
    (tmp / "bad.json").write_text("{bad")
    (tmp / "list.json").write_text("[]")
    (tmp / "latin1.json").write_bytes(b'{"channels": "\xff"}')
    files = {
        "campaign not UTF-8": _variant(tmp, "utf8", GOOD.encode().replace(b'"fin-bad"', b'"fin-\xff"')),
        "calibration.file a directory": _variant(tmp, "caldir", _with("calibration", 'file = "caldir"')),
        "calibration.file bad JSON": _variant(tmp, "badjson", _with("calibration", 'file = "bad.json"')),
        "calibration.file a JSON list": _variant(tmp, "listjson", _with("calibration", 'file = "list.json"')),
        "calibration.file not UTF-8": _variant(tmp, "latin1", _with("calibration", 'file = "latin1.json"')),
        "checklist unknown placeholder": _variant(tmp, "chk", _with("checklist", 'items = ["tank {tank} full"]')),
        "checklist broken brace": _variant(tmp, "chk2", _with("checklist", 'items = ["fin {fin_id mounted"]')),
        "grid value nan": _variant(tmp, "nan", GOOD.replace("[15, 25]", "[15, nan]")),
        "cycles zero": _variant(tmp, "cyc", GOOD.replace("cycles = 2", "cycles = 0")),
        "rest_s nan": _variant(tmp, "rest", GOOD.replace("rest_s = 0.1", "rest_s = nan")),
    }
    cases = []
    for category, name in files.items():
        cases += [(category, "campaign check", ["campaign", "check", name], None),
                  (category, "run", ["run", name, "--out", f"out_{name}", "--yes"], f"out_{name}")]
    urls = {
        "speed=nan": "sim://rigid?speed=nan", "speed=inf": "sim://rigid?speed=inf", "speed=-1": "sim://rigid?speed=-1",
        "stall_ms=nan": "sim://rigid?stall_every=3&stall_ms=nan", "ber=nan": "sim://rigid?ber=nan",
        "ber=2": "sim://rigid?ber=2", "seed=abc": "sim://rigid?seed=abc", "seed=-1": "sim://rigid?seed=-1",
        "window_blocks=-3": "sim://rigid?window_blocks=-3", "grace_ms=0": "sim://rigid?grace_ms=0",
        "unknown option": "sim://rigid?turbo=1", "replay of a missing file": "replay://missing.mcap",
        "replay speed=nan": "replay://d?speed=nan", "replay stall_s=nan": "replay://d?stall_s=nan",
        "replay of a damaged file": "replay://damaged.mcap",
    }
    for i, (category, url) in enumerate(urls.items()):
        cases.append((f"URL {category}", "run", ["run", "good.toml", "--device", url, "--out", f"u{i}", "--yes"],
                      f"u{i}"))
    return cases


def _data_cases(tmp: Path) -> list[tuple[str, str, list[str], str | None]]:
    """Damaged or foreign inputs of the data commands, and output directories of another kind."""
    from analysis.models.artifacts import seal_card

    cases: list[tuple[str, str, list[str], str | None]] = []
    for name, text in (("meta not JSON", b"{not json"), ("meta a list", b"[]"), ("meta not UTF-8", b'{"\xff": 1}')):
        ds = tmp / name.replace(" ", "_")
        shutil.copytree(tmp / "ds", ds)
        (ds / "meta.json").write_bytes(text)
        cases += [(name, "dataset show", ["dataset", "show", ds.name], None),
                  (name, "train", ["train", ds.name, "-o", f"m_{ds.name}", "-f", "linear"], f"m_{ds.name}"),
                  (name, "report", ["report", ds.name, "-o", f"r_{ds.name}"], f"r_{ds.name}")]
    flipped = tmp / "flipped_ds"
    shutil.copytree(tmp / "ds", flipped)
    data = bytearray((flipped / "histories.parquet").read_bytes())
    data[len(data) // 2] ^= 0x10
    (flipped / "histories.parquet").write_bytes(data)
    data = bytearray((flipped / "gaits.parquet").read_bytes())
    data[len(data) // 3] ^= 0x04
    (flipped / "gaits.parquet").write_bytes(data)
    cases += [("table flipped", "dataset show", ["dataset", "show", "flipped_ds"], None),
              ("table flipped", "train", ["train", "flipped_ds", "-o", "m_flip", "-f", "linear"], "m_flip"),
              ("table flipped", "report", ["report", "flipped_ds", "-o", "r_flip"], "r_flip"),
              ("table flipped", "verify", ["verify", "flipped_ds"], None),
              ("table flipped", "evaluate", ["evaluate", "models", "flipped_ds", "-o", "e_flip"], "e_flip")]
    for name, weights in (("weights a string", "weights.pt"), ("weights ../x", {"file": "../x.pt", "sha256": "0"}),
                          ("weights absolute", {"file": "/etc/passwd", "sha256": "0"})):
        models = tmp / f"models_{name.replace(' ', '_').replace('/', '').replace('.', '')}"
        shutil.copytree(tmp / "models", models)
        for card in models.glob("*/*.json"):
            d = json.loads(card.read_text())
            d["weights"] = weights
            card.write_text(json.dumps(seal_card(d)))  # its own checksum matching: the weights check is reached
        cases += [(name, "evaluate", ["evaluate", models.name, "ds", "-o", f"e_{models.name}"], f"e_{models.name}"),
                  (name, "verify", ["verify", models.name], None)]
    (tmp / "camp_bad_journal").mkdir()
    shutil.copytree(tmp / "d", tmp / "camp_bad_journal" / "d")
    j = tmp / "camp_bad_journal" / "d" / "journal.jsonl"
    j.write_text(j.read_text() + '{"type": "gait", "gait_id": 5, "bogus": 1}\n')
    (tmp / "camp_list_line").mkdir()
    shutil.copytree(tmp / "d", tmp / "camp_list_line" / "d")
    j2 = tmp / "camp_list_line" / "d" / "journal.jsonl"
    j2.write_text(j2.read_text() + "[1, 2]\n")
    for name, d in (("journal line of the wrong shape", "camp_bad_journal/d"),
                    ("journal line a list", "camp_list_line/d")):
        cases += [(name, "status", ["status", d], None), (name, "resume", ["resume", d, "--yes"], None),
                  (name, "verify", ["verify", d], None)]
    altered = tmp / "altered"
    shutil.copytree(tmp / "d", altered)
    rec = sorted(altered.glob("*.mcap"))[0]
    data = bytearray(rec.read_bytes())
    data[len(data) // 2] ^= 0x10
    rec.write_bytes(data)
    cases += [("campaign file altered", "status", ["status", "altered"], None),
              ("campaign file altered", "status FILE", ["status", f"altered/{rec.name}"], None),
              ("campaign file altered", "extract --strict", ["extract", "altered", "-o", "x_alt", "--strict"], None),
              ("campaign file altered", "replay", ["replay", "altered"], None),
              ("campaign file altered", "view", ["view", f"altered/{rec.name}", "--save", "alt.rrd"], "alt.rrd"),
              ("campaign file altered", "resume", ["resume", "altered", "--yes"], None),
              ("campaign file altered", "verify", ["verify", "altered"], None),
              ("damaged recording", "extract", ["extract", "damaged.mcap", "-o", "x_dmg"], "x_dmg"),
              ("damaged recording", "view", ["view", "damaged.mcap", "--save", "dmg.rrd"], "dmg.rrd"),
              ("damaged recording", "status", ["status", "damaged.mcap"], None),
              ("damaged recording", "can-export", ["can-export", "damaged.mcap", "dmg.blf"], "dmg.blf"),
              ("damaged recording", "replay", ["replay", "damaged.mcap"], None)]
    (tmp / "view_me.rrd").write_bytes(b"precious viewer file")
    shutil.copy(sorted((tmp / "d").glob("*.mcap"))[0], tmp / "view_me.mcap")
    cases += [("output of another kind", "run", ["run", "good.toml", "--out", "ds", "--yes"], None),
              ("output of another kind", "run", ["run", "good.toml", "--out", "existing", "--yes"], None),
              ("output of another kind", "extract", ["extract", "d", "-o", "models"], None),
              ("output of another kind", "report", ["report", "ds", "-o", "d"], None),
              ("output of another kind", "train", ["train", "ds", "-o", "d", "-f", "linear"], None),
              ("output under a file", "run", ["run", "good.toml", "--out", "existing/keep.txt/x", "--yes"], None),
              ("output under a file", "extract", ["extract", "d", "-o", "existing/keep.txt/x"], None),
              ("output under a file", "report", ["report", "ds", "-o", "existing/keep.txt/x"], None),
              ("output not writable", "run", ["run", "good.toml", "--out", "/proc/finbench-x", "--yes"], None),
              ("output not writable", "extract", ["extract", "d", "-o", "/proc/finbench-x"], None),
              ("output not writable", "report", ["report", "ds", "-o", "/proc/finbench-x"], None),
              ("output not writable", "train", ["train", "ds", "-o", "/proc/finbench-x", "-f", "linear"], None),
              ("existing .rrd without a display", "view", ["view", "view_me.mcap"], None)]
    return cases


def test_issue20_bad_inputs_one_line_no_mix(tmp_path: Path, figures: dict[str, Any]) -> None:
    """The categories of issue 20's 196-case set, rebuilt: every one refused with one line and a non-zero exit, no
    traceback, and no output made, mixed or overwritten (digests of every input before and after)."""
    import torch

    from analysis.models.artifacts import save_model
    from analysis.models.data import load_material
    from analysis.models.training import TrainSettings, train

    torch.set_num_threads(1)
    (tmp_path / "good.toml").write_text(GOOD)
    r = finbench("run", "good.toml", "--out", "d", "--yes", cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-2000:]
    assert finbench("extract", "d", "-o", "ds", cwd=tmp_path).returncode == 0
    data = load_material(write_synthetic_dataset(tmp_path / "synthetic", material="rigid", seed=3, bins=20))
    model, report = train(data, "linear", TrainSettings(seed=0), progress=False)
    save_model(model, data, report, tmp_path / "models")
    shutil.rmtree(tmp_path / "synthetic")
    damaged = bytearray(sorted((tmp_path / "d").glob("*.mcap"))[0].read_bytes())
    damaged[len(damaged) // 2] ^= 0x01
    (tmp_path / "damaged.mcap").write_bytes(damaged)
    (tmp_path / "existing").mkdir()
    (tmp_path / "existing" / "keep.txt").write_text("do not overwrite")
    cases = _campaign_cases(tmp_path) + _data_cases(tmp_path)
    if PROFILE != "full":  # ci: every other case (each is a finbench process); `make reliability` runs all 86
        cases = cases[::2]
    env_no_display = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    problems: list[str] = []
    tracebacks = accepted = mixed = 0
    for category, command, args, made in cases:
        before = _digest(tmp_path)
        r = subprocess.run([sys.executable, "-m", "bench", *args], cwd=tmp_path, capture_output=True, text=True,
                           timeout=300, env=env_no_display, stdin=subprocess.DEVNULL)
        lines = [ln for ln in r.stderr.splitlines()
                 if ln.strip() and not ln.startswith(("warning: ", "Usage:", "Try ", "changed: ", "skipped "))
                 and "%|" not in ln and not ln.startswith("[")]
        if "Traceback" in r.stderr + r.stdout:
            tracebacks += 1
            problems.append(f"{category} / {command}: traceback: {r.stderr.strip()[-400:]}")
        elif r.returncode == 0:
            accepted += 1
            problems.append(f"{category} / {command}: accepted (exit 0): {r.stdout.strip()[-200:]}")
        elif len(lines) != 1:
            problems.append(f"{category} / {command}: {len(lines)} error lines: {lines[:3]}")
        after = _digest(tmp_path)
        changed = {k for k in before if k in after and after[k][0] != before[k][0]}
        new = {k for k in after if k not in before and not k.startswith(("x_", ".")) and "/." not in k}
        new = {k for k in new if not k.endswith("finbench.log") and "/.finbench" not in k}
        if made is not None and (tmp_path / made).exists():
            new.add(made)
        if changed or new:
            mixed += 1
            problems.append(f"{category} / {command}: changed {sorted(changed)[:3]} made {sorted(new)[:3]}")
            for k in new:  # keep the next cases' inputs as they were
                p = tmp_path / k
                shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)
    figures["bad_inputs_issue20"] = {"tried": len(cases), "commands": len({c for _, c, _, _ in cases}),
                                     "categories": len({c for c, _, _, _ in cases}), "tracebacks": tracebacks,
                                     "accepted": accepted, "mixed_or_overwritten": mixed}
    assert not problems, f"{len(problems)} of {len(cases)}:\n" + "\n".join(problems)
