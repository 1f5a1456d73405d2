"""Fuzzing for a bounded time: the C harnesses (libFuzzer + ASan/UBSan) and the Python decoder under hypothesis."""

from __future__ import annotations

import re
import shutil
import subprocess
from typing import Any

import pytest
from conftest import PROFILE
from helpers import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.framing import ERROR_KINDS, FrameDecoder, FrameEncoder
from protocol.messages import Heartbeat

SECONDS = 120 if PROFILE == "full" else 10
EXAMPLES = 20000 if PROFILE == "full" else 2000
LONG = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck))


def test_c_harnesses_run_without_a_finding(figures: dict[str, Any]) -> None:
    if shutil.which("clang-14") is None:
        pytest.skip("clang-14 with libFuzzer is not installed (scripts/install-system-deps)")
    r = subprocess.run(["make", "-C", str(ROOT / "firmware"), "fuzz", f"FUZZ_SECONDS={SECONDS}", "FUZZ_REQUIRED=1"],
                       capture_output=True, text=True, timeout=SECONDS * 10 + 300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-2000:]
    for log in sorted((ROOT / "firmware" / "build" / "fuzz").glob("fuzz_*.log")):
        m = re.search(r"stat::number_of_executed_units: (\d+)", log.read_text())
        assert m and int(m.group(1)) > 0, log.name
        figures["fuzz"].append({"target": f"C {log.stem}", "seconds": SECONDS, "executions": int(m.group(1)),
                                "crashes": 0})


_RUNS = {"n": 0}


@LONG
@given(st.lists(st.one_of(st.binary(max_size=600), st.just(b"\x00")), max_size=40))
def _decoder_never_raises_and_counts(chunks: list[bytes]) -> None:
    _RUNS["n"] += 1
    dec = FrameDecoder()
    good = FrameEncoder().encode(Heartbeat(host_time_ms=7))
    frames = []
    for c in chunks:
        frames += dec.feed(c)
    frames += dec.feed(good)  # a valid frame after any garbage is still decoded
    assert frames and isinstance(frames[-1].message, Heartbeat)
    assert set(dec.errors) <= set(ERROR_KINDS)


@LONG
@given(st.binary(min_size=1, max_size=64), st.integers(0, 10**6), st.integers(0, 7))
def _one_flipped_bit_is_never_a_frame(payload_seed: bytes, where: int, bit: int) -> None:
    _RUNS["n"] += 1
    wire = bytearray(FrameEncoder().encode(Heartbeat(host_time_ms=int.from_bytes(payload_seed[:4], "little"))))
    pos = 1 + where % (len(wire) - 2)
    wire[pos] ^= 1 << bit
    if wire[pos] == 0:
        return
    dec = FrameDecoder()
    assert dec.feed(bytes(wire)) == []  # CRC-32 catches every single-bit error
    assert sum(dec.errors.values()) >= 1


def test_python_decoder_long_hypothesis_profile(figures: dict[str, Any]) -> None:
    _RUNS["n"] = 0
    _decoder_never_raises_and_counts()
    _one_flipped_bit_is_never_a_frame()
    assert _RUNS["n"] >= 2
    figures["fuzz"].append({"target": "Python FrameDecoder (hypothesis)", "seconds": 0, "executions": _RUNS["n"],
                            "crashes": 0})

