"""`finbench decode`: every valid vector once and in order through garbage; summary on stderr; exit codes."""

from __future__ import annotations

import json
import random
import subprocess
import sys

from click.testing import CliRunner

from bench.cli import main


def _capture(valid_vectors, seed: int) -> bytes:
    rng = random.Random(seed)
    out = bytearray()
    for v in valid_vectors:
        out += rng.randbytes(rng.randint(1, 64))
        out += bytes.fromhex(v["hex"])
    return bytes(out + rng.randbytes(9))


def test_decode_prints_every_valid_message_once_in_order(tmp_path, valid_vectors):
    cap = tmp_path / "capture.bin"
    cap.write_bytes(_capture(valid_vectors, seed=3))
    proc = subprocess.run(
        [sys.executable, "-m", "bench", "decode", str(cap)], capture_output=True, text=True, check=False
    )
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(x) for x in proc.stdout.splitlines()]
    assert [(x["type"], x["seq"], x["fields"]) for x in lines] == [
        (v["type"], v["seq"], v["fields"]) for v in valid_vectors
    ]
    assert f"{len(valid_vectors)} frames" in proc.stderr
    assert "crc" in proc.stderr and "framing" in proc.stderr


def test_decode_counts_errors_of_malformed_vectors(tmp_path, malformed_vectors):
    bad = next(v for v in malformed_vectors if v["name"] == "bad_crc")
    cap = tmp_path / "bad.bin"
    cap.write_bytes(bytes.fromhex(bad["hex"]))
    res = CliRunner().invoke(main, ["decode", str(cap)])
    assert res.exit_code == 0
    assert res.stdout == ""
    assert "crc 1" in res.stderr


def test_decode_unreadable_file_fails_with_one_line(tmp_path):
    res = CliRunner().invoke(main, ["decode", str(tmp_path / "missing.bin")])
    assert res.exit_code != 0
    assert "cannot read" in res.output and "missing.bin" in res.output
    assert len(res.output.strip().splitlines()) == 1


def test_version_and_help_list_commands():
    res = CliRunner().invoke(main, ["--version"])
    assert res.exit_code == 0 and "0.1.0" in res.output
    res = CliRunner().invoke(main, ["--help"])
    assert "decode" in res.output
