"""Processor in the loop: the Cortex-M4F images in qemu-system-arm (netduinoplus2), through qemu:// and the board
image's own USART2. Each test prints the figures it measures (run with -s to see them)."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from bench.device import Device
from bench.session import DeviceFaulted, Session
from bench.transport import TransportError, check_url, open_link
from bench.transport.qemu import EXIT_FAULT, QemuLink, pil_image
from domain.channels import BY_FIELD
from domain.gait import Gait
from domain.recording.reader import read_recording
from protocol.messages import Estop, Event, EventKind, Info, Samples, State, Status, TareResult

ROOT = Path(__file__).resolve().parents[2]
FIRMWARE = ROOT / "firmware"
PIL = "qemu://pdms-1-10?seed=1"
#: per-gait means of the qemu:// campaign against fin-sim's (same seed): the two builds differ only in libm (glibc
#: against newlib) in the last bits, through the plant's sin/cos/exp and the gait generator's; measured 0 (bit
#: for bit) on the development machine; the tolerance leaves room for a 1-ulp difference growing through the loop.
TOLERANCE = {"thrust_n": 1e-3, "lift_n": 1e-3, "side_n": 1e-3, "power_w": 1e-3, "stroke_current_a": 1e-3,
             "pitch_current_a": 1e-3, "measured_stroke_amplitude_deg": 0.01, "measured_pitch_amplitude_deg": 0.01,
             "measured_phase_offset_deg": 0.1}
CAMPAIGN = """
[campaign]
material = "pdms-1-10"
fin_id = "fin-pil"
operator = "pytest"
device = "{device}"
[gait]
cycles = 10
rest_s = 0.2
settle_s = 0.2
[grid]
frequency_hz = [1.5, 2.0]
stroke_amplitude_deg = [20, 35]
pitch_amplitude_deg = [20]
stroke_pitch_offset_deg = [0]
"""


@pytest.fixture(scope="module", autouse=True)
def images() -> None:
    """fin-sim and the Cortex-M images, built now if needed; qemu-system-arm must be installed (CI installs it)."""
    proc = subprocess.run(["make", "-C", str(FIRMWARE), "host", "mcu"], capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail(f"could not build the images (make -C firmware host mcu):\n{proc.stdout[-3000:]}"
                    f"{proc.stderr[-2000:]}")
    try:
        check_url(PIL)
    except TransportError as exc:
        pytest.fail(str(exc))


def _amps(block: Samples, field: str) -> np.ndarray:
    ch = BY_FIELD[field]
    return (block.samples[field].astype(float) - ch.zero_counts) * ch.per_count


def _take(s: Session, match, limit: int = 2000):  # type: ignore[no-untyped-def]
    for _ in range(limit):
        r = s.next(5.0)
        assert r is not None, "the image stopped answering"
        if match(r.message):
            return r.message
    raise AssertionError("not seen")


def test_a_missing_qemu_is_one_line_naming_the_package(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("FINBENCH_QEMU", "qemu-system-arm-not-installed")
    for call in (check_url, open_link):
        with pytest.raises(TransportError) as err:
            call(PIL)
        assert "qemu-system-arm" in str(err.value) and "\n" not in str(err.value)


def test_bad_qemu_urls_are_refused_by_name() -> None:
    for url, word in (("qemu://nylon?seed=1", "valid: "), ("qemu://rigid?speed=max", "unknown option 'speed'"),
                      ("qemu://rigid?inject=meteor", "inject")):
        with pytest.raises(TransportError, match=word):
            check_url(url)


def test_the_board_image_answers_hello_with_info() -> None:
    """fin-mcu.elf, the board's image (no plant): USART2 transmits by polling TXE, which QEMU needs."""
    elf = FIRMWARE / "build" / "mcu" / "fin-mcu.elf"
    link = QemuLink("qemu board image", elf, semihosting=None, lockstep=False)
    try:
        dev = Device.attach(link)
        t0 = time.monotonic()
        info = None
        while info is None and time.monotonic() - t0 < 10:  # bytes sent before USART2 is up are lost: ask again
            try:
                info = dev.connect(timeout=0.5)
            except Exception:  # noqa: BLE001 - a HELLO that went out too early gets no answer
                info = None
        assert isinstance(info, Info), "no INFO from fin-mcu.elf"
        print(f"\nboard image: INFO after {time.monotonic() - t0:.2f} s: {info.firmware_build_id} {info.device_id}")
        assert info.firmware_build_id.startswith("fin-mcu-") and info.control_rate_hz == 1000
        status = dev.status()
        # QEMU's ADC model never sets EOC: the board image reports its sensor fault, once, with actuators off
        print(f"board image: STATUS {State(status.state).name} flags {status.fault_flags}")
        assert isinstance(status, Status)
    finally:
        link.close()


def test_pil_hello_info_and_the_same_board_as_fin_sim(fin_sim: Path) -> None:
    t0 = time.monotonic()
    with Device.open(PIL) as dev:
        assert dev.info is not None and dev.info.device_id == "pil-pdms-1-10"
        assert dev.info.firmware_build_id.startswith("fin-pil-") and dev.link.lockstep
        print(f"\nqemu://: boot + HELLO -> INFO in {time.monotonic() - t0:.2f} s")
    truth = json.loads(subprocess.run([str(fin_sim), "--material", "pdms-1-10", "--seed", "1", "--board-truth"],
                                      capture_output=True, text=True, check=True).stdout)
    link = QemuLink("qemu board truth", pil_image(), ["fin-pil", "--material", "pdms-1-10", "--seed", "1",
                                                      "--board-truth"], wait_ready=False)
    try:
        link.process.wait(timeout=10)
        time.sleep(0.1)
        line = next(x for x in link.console if x.startswith("fin-pil: board"))
    finally:
        link.close()
    parts = dict(p.split("=") for p in line.removeprefix("fin-pil: board ").split())
    for key in ("gain", "offset_counts", "crosstalk"):
        pil = np.array([np.frombuffer(int(h, 16).to_bytes(8, "little"), dtype="<f8")[0]
                        for h in parts[key].split(",")])
        host = np.array(truth[key])
        diff = float(np.max(np.abs(pil - host)))
        print(f"board truth {key}: max |qemu - fin-sim| = {diff:.3g}")
        np.testing.assert_allclose(pil, host, rtol=1e-12, atol=1e-12)


def _start_gait(s: Session) -> None:
    s.tare(100)
    _take(s, lambda m: isinstance(m, TareResult))
    s.set_gait(Gait(2.0, 30.0, 20.0, 0.0), cycles=20)
    s.start()
    _take(s, lambda m: isinstance(m, Event) and m.kind == EventKind.CYCLE_BOUNDARY and m.cycle >= 2)


def _currents_after(dev: Device, kind: EventKind, seen: list) -> tuple[float, float]:  # type: ignore[type-arg]
    """Mean |bridge current| (A) of the blocks that began after the event, and the event's sample index."""
    event = next(m for m in seen if isinstance(m, Event) and m.kind == kind)
    blocks: list[Samples] = []
    t0 = time.monotonic()
    while len(blocks) < 4 and time.monotonic() - t0 < 20:
        r = dev.next_received(1.0)
        if r is not None and isinstance(r.message, Samples) and r.message.first_index > event.sample_index + 5:
            blocks.append(r.message)
    assert len(blocks) == 4, "no samples after the stop"
    amps = np.concatenate([np.abs(_amps(b, f)) for b in blocks for f in ("stroke_current", "pitch_current")])
    return float(amps.mean()), float(event.sample_index)


def test_estop_stops_the_actuators_in_the_image() -> None:
    seen: list = []  # type: ignore[type-arg]
    with Session.open(PIL, handler=lambda r: seen.append(r.message)) as s:
        _start_gait(s)
        running = [b for b in seen[-20:] if isinstance(b, Samples)][-1]
        before = float(np.mean([np.abs(_amps(running, f)).mean() for f in ("stroke_current", "pitch_current")]))
        s.device.send(Estop())
        with pytest.raises(DeviceFaulted, match="ESTOP"):
            _take(s, lambda m: False)
        after, _ = _currents_after(s.device, EventKind.ESTOP, seen)
        print(f"\nESTOP: mean |bridge current| {before:.3f} A running -> {after:.3f} A after (quiescent 0.012 A)")
        assert before > 0.1 and after < 0.05


def test_the_watchdog_stops_the_actuators_in_the_image() -> None:
    seen: list = []  # type: ignore[type-arg]
    with Session.open(PIL + "&grace_ms=200", handler=lambda r: seen.append(r.message)) as s:
        _start_gait(s)
        t_silent = time.monotonic()
        time.sleep(1.5)  # a silent host: after the grace the image runs on in real time and its watchdog trips
        with pytest.raises(DeviceFaulted, match="WATCHDOG_TRIP"):
            _take(s, lambda m: False)
        after, _ = _currents_after(s.device, EventKind.WATCHDOG_TRIP, seen)
        status = s.device.status()
        print(f"\nwatchdog: tripped (FAULT flags {status.fault_flags}) after {time.monotonic() - t_silent:.2f} s of "
              f"host silence; mean |bridge current| after: {after:.3f} A")
        assert status.state == State.FAULT and status.fault_flags & 1 and after < 0.05


def _finbench(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "bench", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def test_a_campaign_through_qemu_equals_fin_sim(tmp_path: Path, fin_sim: Path) -> None:
    """4 gaits through qemu://pdms-1-10?seed=1 and sim://pdms-1-10?seed=1: the same per-gait means."""
    tables, walls = {}, {}
    for name, url in (("qemu", PIL), ("sim", "sim://pdms-1-10?seed=1&speed=max")):
        campaign = tmp_path / f"{name}.toml"
        campaign.write_text(CAMPAIGN.format(device=url))
        t0 = time.monotonic()
        run = _finbench("run", str(campaign), "--out", str(tmp_path / name), "--yes", cwd=tmp_path)
        walls[name] = time.monotonic() - t0
        assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
        ext = _finbench("extract", str(tmp_path / name), "-o", str(tmp_path / f"{name}-ds"), cwd=tmp_path)
        assert ext.returncode == 0, ext.stdout[-3000:] + ext.stderr[-3000:]
        tables[name] = pd.read_parquet(tmp_path / f"{name}-ds" / "gaits.parquet").set_index("gait_id").sort_index()
    q, s = tables["qemu"], tables["sim"]
    assert list(q.index) == list(s.index) and len(q) == 4
    print(f"\ncampaign wall time: qemu:// {walls['qemu']:.1f} s, sim:// {walls['sim']:.1f} s")
    worst = {}
    for col in TOLERANCE:
        diff = (q[col] - s[col]).abs()
        worst[col] = float(diff.max())
        for gait, d in diff.items():
            print(f"  {gait} {col}: qemu {q.at[gait, col]:.6f} sim {s.at[gait, col]:.6f} |diff| {d:.3g}")
    print("max |qemu - fin-sim| per column: " + ", ".join(f"{c} {v:.3g}" for c, v in worst.items()))
    same = total = 0
    for path in sorted((tmp_path / "qemu").glob("*.mcap")):  # and the raw ADC counts themselves, sample by sample
        a, b = (read_recording(tmp_path / d / path.name).sample_rows() for d in ("qemu", "sim"))
        n = min(len(a), len(b))
        same += int(np.count_nonzero(a[:n] == b[:n]))
        total += max(len(a), len(b))
    print(f"samples identical in both recordings: {same} of {total}")
    for col, tol in TOLERANCE.items():
        assert worst[col] <= tol, f"{col}: {worst[col]} > {tol}"
    assert (q["cycles_used"] == s["cycles_used"]).all()


@pytest.mark.parametrize("kind", ["hardfault", "stack"])
def test_an_injected_fault_is_reported_with_the_fault_registers(kind: str) -> None:
    with Session.open(f"{PIL}&inject={kind}") as s:
        link = s.link
        assert isinstance(link, QemuLink)
        s.tare(50)
        _take(s, lambda m: isinstance(m, TareResult))
        s.set_gait(Gait(1.5, 20.0, 20.0, 0.0), cycles=2)
        t0 = time.monotonic()
        s.start()  # the fault-injection build faults when the gait starts
        with pytest.raises(DeviceFaulted, match="FAULT"):
            _take(s, lambda m: False)
        t_event = time.monotonic() - t0
        link.process.wait(timeout=5)
        t_exit = time.monotonic() - t0
        time.sleep(0.05)
        report = link.fault_report
    print(f"\n{kind}: EVENT FAULT {t_event * 1000:.0f} ms after START, exit {link.exit_status()} after "
          f"{t_exit * 1000:.0f} ms\n  {report}")
    assert link.exit_status() == EXIT_FAULT and report is not None
    assert t_event < 1.0 and t_exit < 1.0
    for reg in ("cfsr=0x", "hfsr=0x", "bfar=0x", "sp=0x"):
        assert reg in report
    if kind == "hardfault":
        assert "bfar=0x60000000" in report and "pc=0x" in report
    else:
        assert "stack overflow" in report or "cfsr=0x0000" not in report
