"""The fault-injecting link: seeded and reproducible, chunking-independent, URL options checked, proxy end to end."""

from __future__ import annotations

import subprocess
import sys

import pytest

from bench.device import Device
from bench.transport import TransportError, parse_sim_url
from bench.transport.faults import ByteFaults, FaultSpec, parse_fault_options
from bench.transport.serial_port import SerialLink
from bench.transport.sim import parse_sim_faults
from protocol.messages import Samples

DATA = bytes(range(1, 256)) * 400


def _through(spec: FaultSpec, chunks: list[int]) -> bytes:
    faults, out, pos = ByteFaults(spec, [spec.fault_seed, 1]), b"", 0
    for n in chunks:
        out += faults.apply(DATA[pos:pos + n])
        pos += n
    return out


def test_same_seed_same_faults_whatever_the_chunking() -> None:
    spec = FaultSpec(ber=1e-4, drop=1e-3, dup=1e-3, fault_seed=4)
    one = _through(spec, [len(DATA)])
    assert one == _through(spec, [7, 1000, 3, len(DATA)])
    assert one != DATA and one != _through(FaultSpec(ber=1e-4, drop=1e-3, dup=1e-3, fault_seed=5), [len(DATA)])
    assert _through(FaultSpec(), [len(DATA)]) == DATA


def test_sim_url_fault_options_stay_off_fin_sims_command_line() -> None:
    url = "sim://rigid?seed=9&speed=max&ber=1e-5&disconnect_every=300"
    assert parse_sim_url(url) == ("rigid", {"seed": "9", "speed": "max"})
    spec = parse_sim_faults(url)
    assert spec.ber == 1e-5 and spec.disconnect_every == 300 and spec.fault_seed == 9
    with pytest.raises(TransportError, match="probability"):
        parse_fault_options({"drop": "2"}, url)
    with pytest.raises(TransportError, match="bad value 'x' for stall_every"):
        parse_fault_options({"stall_every": "x"}, url)


def test_fault_proxy_forwards_sim_with_faults(fin_sim: object) -> None:
    proc = subprocess.Popen([sys.executable, "-m", "bench", "fault-proxy", "sim://rigid?seed=1", "pty", "--ber",
                             "1e-5", "--seed", "3", "--seconds", "60"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().split()[1]
        dev = Device(SerialLink("proxy", port), heartbeat_s=None)
        assert dev.connect().device_id
        blocks = 0
        for _ in range(400):
            f = dev.next_frame(3.0)
            if f is None:
                break
            blocks += isinstance(f.message, Samples)
        stats = dev.stats()
        dev.close()
        assert blocks > 100 and stats["crc"] + stats["framing"] + stats["length"] > 0
    finally:
        proc.terminate()
        proc.wait(timeout=10)


@pytest.mark.parametrize("seconds", ["-1", "nan", "inf"])
def test_fault_proxy_refuses_bad_seconds_before_it_opens_the_device(seconds: str) -> None:
    from click.testing import CliRunner

    from bench.cli import main

    # a device that cannot open: the refusal must come first (-1 and nan forwarded until Ctrl-C)
    res = CliRunner().invoke(main, ["fault-proxy", "sim://nofin", "--seconds", seconds])
    assert res.exit_code == 2 and "Traceback" not in res.output
    assert res.output.splitlines() == [f"finbench fault-proxy: bad --seconds {seconds} (a finite number of seconds "
                                       ">= 0; 0: until Ctrl-C)"]
