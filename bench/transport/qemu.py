"""qemu://MATERIAL?seed=S: the Cortex-M4F processor-in-the-loop image in qemu-system-arm, on a pseudo-terminal.

The image (firmware/build/pil/fin-pil.elf, `make -C firmware pil`) is the firmware core and the simulated plant
compiled for the STM32F405 and booted on QEMU's `netduinoplus2` machine: `-kernel ELF -serial null -serial PTY`, the
first USART unused and USART2, the controller's link, on a pseudo-terminal this module opens (so no byte is lost
before the host is there). Its command line (material, seed) comes through semihosting, which is also its console:
a `fin-pil: ready` line when USART2 is up, the fault registers after a CPU fault (exit status 70), the budget
figures. The protocol is the unchanged one, in lockstep as fin-sim speaks it: the image's time is the plant's
simulated time, released by heartbeats (firmware/README.md, "Processor in the loop"), so `Link.lockstep` is true.

Options: seed, grace_ms, window_blocks (as sim://), the line faults of bench.transport.faults, and two for tests
and measurements: `inject=hardfault|stack` boots the fault-injection build, which faults when the first gait
starts; `budget=1` runs under `-icount shift=0` with the image's instruction and stack meter on.
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import select
import shutil
import signal
import subprocess
import termios
import threading
import time
import tty
from pathlib import Path

from bench.transport.base import Link, TransportError
from bench.transport.child import stop_process
from bench.transport.faults import FAULT_OPTIONS, FaultSpec, open_with_faults, parse_fault_options
from bench.transport.url import DeviceUrl
from domain import materials

REPO = Path(__file__).resolve().parents[2]
PIL_DIR = REPO / "firmware" / "build" / "pil"
QEMU_PACKAGE = "qemu-system-arm"
MACHINE = "netduinoplus2"
#: qemu:// options -> the image's command-line option
QEMU_OPTIONS = {"seed": "--seed", "grace_ms": "--grace-ms", "window_blocks": "--window-blocks"}
INJECT_KINDS = ("hardfault", "stack")
TEST_OPTIONS = ("inject", "budget")
#: options that change no data (bench.transport.device_key): pacing, link faults, the meter; the seed is the board
NEUTRAL_OPTIONS = frozenset({"grace_ms", "window_blocks", "budget", *FAULT_OPTIONS})
EXIT_USAGE, EXIT_FAULT = 2, 70  #: the image's exit codes (firmware/port/pil/pil_semihost.h)
READY_S = 10.0  #: wall seconds for the image's ready line


def qemu_path() -> str:
    """qemu-system-arm ($FINBENCH_QEMU or the one on PATH); one-line TransportError naming the package if missing."""
    exe = os.environ.get("FINBENCH_QEMU", QEMU_PACKAGE)
    found = shutil.which(exe)
    if found is None:
        raise TransportError(f"{exe} not found: install the Debian package {QEMU_PACKAGE} (apt-get install "
                             f"--no-install-recommends {QEMU_PACKAGE}, or scripts/install-system-deps)")
    return found


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the process that started it dies (Linux prctl PR_SET_PDEATHSIG), so
    a host killed without closing the link leaves no emulator behind (QEMU, unlike fin-sim, outlives its pty)."""
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def pil_image(fault_injection: bool = False) -> Path:
    """The processor-in-the-loop ELF: $FINBENCH_PIL_ELF, or firmware/build/pil/fin-pil.elf (-fault.elf for inject)."""
    name = "fin-pil-fault.elf" if fault_injection else "fin-pil.elf"
    env = os.environ.get("FINBENCH_PIL_FAULT_ELF" if fault_injection else "FINBENCH_PIL_ELF")
    return Path(env) if env else PIL_DIR / name


class QemuLink(Link):
    """qemu-system-arm running an image, its USART2 on a pseudo-terminal held here (the master end).

    `semihosting`: the image's command line (None for an image without semihosting, such as the board image
    fin-mcu.elf, which then has no console and no ready line); `wait_ready` waits for the image's ready line (not
    for a run that only prints and exits). `console` holds what the image wrote there.
    """

    def __init__(self, url: str, image: Path, semihosting: list[str] | None, icount: bool = False,
                 lockstep: bool = True, timeout: float = 0.1, wait_ready: bool = True) -> None:
        self.url = url
        self.timeout = timeout
        self._lockstep = lockstep
        self.console: list[str] = []
        self._ready = threading.Event()
        exe = qemu_path()
        if not image.exists():
            raise TransportError(f"{image} not found: run `make -C firmware pil` (or set FINBENCH_PIL_ELF)")
        self._master, slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(slave)
        fcntl.fcntl(self._master, fcntl.F_SETFL, fcntl.fcntl(self._master, fcntl.F_GETFL) | os.O_NONBLOCK)
        args = [exe, "-M", MACHINE, "-display", "none", "-monitor", "none", "-nodefaults",
                "-serial", "null", "-serial", os.ttyname(slave), "-kernel", str(image)]
        if semihosting is not None:
            args += ["-semihosting-config", "enable=on,target=native," + ",".join(f"arg={a}" for a in semihosting)]
        if icount:
            args += ["-icount", "shift=0"]
        self._process = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                        stderr=subprocess.PIPE, text=True, preexec_fn=_die_with_parent)
        self._reader = threading.Thread(target=self._read_console, name="qemu-console", daemon=True)
        self._reader.start()
        try:
            if semihosting is not None and wait_ready:
                self._wait_ready()
        except BaseException:
            os.close(slave)
            self.close()
            raise
        os.close(slave)  # QEMU holds its own: from now on its exit shows up as EIO on the master

    # ------------------------------------------------------------------ process and console

    def _read_console(self) -> None:
        assert self._process.stderr is not None
        for line in self._process.stderr:
            self.console.append(line.rstrip("\n"))
            if line.startswith("fin-pil: ready"):
                self._ready.set()

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + READY_S
        while not self._ready.wait(0.02):
            if self._process.poll() is not None or time.monotonic() > deadline:
                self._process.poll()
                self._reader.join(1.0)
                why = self.console[-1] if self.console else f"no ready line within {READY_S:.0f} s"
                raise TransportError(f"{self.url}: the PIL image did not start: {why}")

    @property
    def fault_report(self) -> str | None:
        """The image's fault line (exception, CFSR, HFSR, MMFAR, BFAR, PC, LR...) if it faulted."""
        return next((line for line in self.console if line.startswith("fin-pil: FAULT")), None)

    def exit_status(self) -> int | None:
        return self._process.poll()

    def _lost(self) -> OSError:
        code = self._process.poll()
        if code is None:
            try:
                code = self._process.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                code = None
        self._reader.join(1.0)
        if code == EXIT_FAULT:
            return OSError(f"the image stopped on a CPU fault (exit {code}): {self.fault_report or 'no report'}")
        last = self.console[-1] if self.console else ""
        return OSError(f"qemu-system-arm exited ({code}){': ' + last if last else ''}")

    # ------------------------------------------------------------------ Link

    @property
    def lockstep(self) -> bool:
        """The PIL image paces its simulated time by the host's heartbeats, as fin-sim does."""
        return self._lockstep

    @property
    def process(self) -> subprocess.Popen:
        """qemu-system-arm, the child serving the link."""
        return self._process

    @property
    def in_waiting(self) -> int:
        buf = fcntl.ioctl(self._master, termios.FIONREAD, b"\0\0\0\0")
        return int.from_bytes(buf, "little")

    def read(self, size: int = 1) -> bytes:
        timeout = self.timeout
        ready, _, _ = select.select([self._master], [], [], timeout)
        if not ready:
            return b""
        try:
            return os.read(self._master, size)
        except BlockingIOError:
            return b""
        except OSError:
            raise self._lost() from None

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            try:
                n = os.write(self._master, view)
            except BlockingIOError:
                n = 0
            except OSError:
                raise self._lost() from None
            view = view[n:]
            if view:
                if self._process.poll() is not None:
                    raise self._lost()
                select.select([], [self._master], [], 0.1)
        return len(data)

    def close(self) -> None:
        stop_process(self._process)
        if self._master >= 0:
            os.close(self._master)
            self._master = -1
        self._reader.join(1.0)
        if self._process.stderr:
            self._process.stderr.close()



def qemu_material(url: DeviceUrl) -> str:
    """The material a qemu:// URL names."""
    return url.target.strip("/")


def parse_qemu_url(url: str | DeviceUrl) -> tuple[str, dict[str, str], dict[str, str]]:
    """qemu://MATERIAL?opt=value -> (material, image options, test options); one-line TransportError if unknown."""
    url = DeviceUrl.parse(url)
    material = qemu_material(url)
    valid = sorted(materials.names())
    if material not in valid:
        raise TransportError(f"unknown material '{material}' in {url} (valid: {', '.join(valid)})")
    options: dict[str, str] = {}
    tests: dict[str, str] = {}
    for key, value in url.options:
        if key in FAULT_OPTIONS:
            continue
        if key in TEST_OPTIONS:
            tests[key] = value
            continue
        if key not in QEMU_OPTIONS:
            names = ", ".join([*QEMU_OPTIONS, *TEST_OPTIONS, *FAULT_OPTIONS])
            raise TransportError(f"unknown option '{key}' in {url} (valid: {names})")
        if not value.isdigit():
            raise TransportError(f"bad {key} '{value}' in {url} (a whole number)")
        options[key] = value
    if "inject" in tests and tests["inject"] not in INJECT_KINDS:
        raise TransportError(f"bad inject '{tests['inject']}' in {url} (valid: {', '.join(INJECT_KINDS)})")
    if tests.get("budget", "1") not in ("0", "1"):
        raise TransportError(f"bad budget '{tests['budget']}' in {url} (0 or 1)")
    return material, options, tests


def _fault_spec(url: DeviceUrl, options: dict[str, str]) -> FaultSpec:
    faults = {k: v for k, v in url.options if k in FAULT_OPTIONS}
    return parse_fault_options(faults, url.text, int(options.get("seed", "0")))


def check_url(url: DeviceUrl) -> None:
    """The material, the options, and that qemu-system-arm is installed."""
    material, options, _ = parse_qemu_url(url)
    _fault_spec(url, options)
    qemu_path()


def open_pil(url: str, material: str, options: dict[str, str], tests: dict[str, str]) -> QemuLink:
    """Boots the PIL image for a material with the image options (and test options) given."""
    inject = tests.get("inject")
    budget = tests.get("budget") == "1"
    args = ["fin-pil", "--material", material]
    for key, value in options.items():
        args += [QEMU_OPTIONS[key], value]
    if inject:
        args += ["--inject-fault", inject]
    if budget:
        args += ["--budget"]
    return QemuLink(url, pil_image(fault_injection=inject is not None), args, icount=budget)


def open_url(url: DeviceUrl) -> Link:
    """Boot the PIL image for a qemu:// URL and open its USART (through the fault link if faults are asked)."""
    material, options, tests = parse_qemu_url(url)
    spec = _fault_spec(url, options)
    return open_with_faults(url.text, spec, lambda: open_pil(url.text, material, options, tests))
