"""sim://MATERIAL?seed=S&speed=X: fin-sim (firmware core + plant) launched on a pseudo-terminal, opened with pyserial.

Faults (bit errors, lost and duplicated bytes, stalls, disconnects, resets) are URL options of sim:// (DESIGN rule 5):
they wrap the pty in bench.transport.faults.FaultLink and never reach fin-sim's command line. Options listed in
neither SIM_OPTIONS nor FAULT_OPTIONS are refused by name.
"""

from __future__ import annotations

import math
import os
import subprocess
import time
from pathlib import Path

from bench.transport.base import Link, TransportError
from bench.transport.child import PortProcess
from bench.transport.faults import FAULT_OPTIONS, FaultSpec, open_with_faults, parse_fault_options
from bench.transport.serial_port import SerialLink
from bench.transport.url import DeviceUrl
from domain import materials
from domain.materials import MATERIALS_DIR

REPO = Path(__file__).resolve().parents[2]
FIN_SIM_DEFAULT = REPO / "firmware" / "build" / "fin-sim"

#: sim:// query options -> fin-sim command-line option
SIM_OPTIONS = {"seed": "--seed", "speed": "--speed", "grace_ms": "--grace-ms", "window_blocks": "--window-blocks"}
#: options that change no data: pacing, and the faults injected on the link (a faulty cable is not another board);
#: the seed is the simulated board and its noise, so it is not one of them (bench.transport.device_key)
NEUTRAL_OPTIONS = frozenset({"speed", "grace_ms", "window_blocks", *FAULT_OPTIONS})


def sim_materials() -> list[str]:
    """Material names the simulated bench knows (domain.materials: one TOML file each), sorted."""
    return sorted(materials.names())


def fin_sim_path() -> Path:
    """The fin-sim executable: $FINBENCH_FIN_SIM or firmware/build/fin-sim in this checkout."""
    return Path(os.environ.get("FINBENCH_FIN_SIM", FIN_SIM_DEFAULT))


class SimProcess(PortProcess):
    """A running fin-sim: started with a material and sim:// options, its pseudo-terminal path in `port`."""

    def __init__(self, material: str, options: dict[str, str] | None = None) -> None:
        exe = fin_sim_path()
        if not exe.exists():
            raise TransportError(f"{exe} not found: run `make -C firmware host` (or set FINBENCH_FIN_SIM)")
        args = [str(exe), "--material", material, "--materials-dir", str(MATERIALS_DIR)]
        for key, value in (options or {}).items():
            args += [SIM_OPTIONS[key], value]
        super().__init__(args, "fin-sim")


class SimLink(SerialLink):
    """fin-sim started as a child process; its pseudo-terminal opened with pyserial. close() stops the process."""

    def __init__(self, url: str, material: str, options: dict[str, str]) -> None:
        self.sim = SimProcess(material, options)
        self.port = self.sim.port
        try:
            super().__init__(url, self.port)
        except TransportError:
            self.sim.stop()
            raise

    @property
    def lockstep(self) -> bool:
        """fin-sim paces its output by the host's heartbeats (firmware/README.md): no wall-clock keep-alive."""
        return True

    @property
    def process(self) -> subprocess.Popen:
        return self.sim.process

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.sim.stop()


def sim_material(url: DeviceUrl) -> str:
    """The material a sim:// URL names (its target without slashes)."""
    return url.target.strip("/")


def parse_sim_url(url: str | DeviceUrl) -> tuple[str, dict[str, str]]:
    """sim://MATERIAL?opt=value... -> (material, fin-sim options); one-line TransportError for anything unknown.

    Fault options (FAULT_OPTIONS) are accepted and left out of the result: parse_sim_faults reads them.
    """
    url = DeviceUrl.parse(url)
    material = sim_material(url)
    valid = sim_materials()
    if material not in valid:
        raise TransportError(f"unknown material '{material}' in {url} (valid: {', '.join(valid)})")
    options: dict[str, str] = {}
    for key, value in url.options:
        if key in FAULT_OPTIONS:
            continue
        if key not in SIM_OPTIONS:
            valid = ", ".join([*SIM_OPTIONS, *FAULT_OPTIONS])
            raise TransportError(f"unknown option '{key}' in {url} (valid: {valid})")
        options[key] = value
    if "speed" in options and options["speed"] != "max":
        try:
            speed = float(options["speed"])
            if not (math.isfinite(speed) and speed > 0):  # nan and inf too
                raise ValueError
        except ValueError:
            raise TransportError(f"bad speed '{options['speed']}' in {url} (a positive number or max)") from None
    for key, low, what in (("seed", 0, "an integer >= 0"), ("grace_ms", 1, "an integer >= 1 (milliseconds)"),
                           ("window_blocks", 1, "an integer >= 1")):
        if key in options:  # range-checked here, so fin-sim is never started with a value it refuses
            try:
                value = int(options[key], 0 if key == "seed" else 10)
                high = 2**63 if key == "seed" else 2**31
                if not low <= value < high:
                    raise ValueError
            except ValueError:
                raise TransportError(f"bad {key} '{options[key]}' in {url} ({what})") from None
    return material, options


def parse_sim_faults(url: str | DeviceUrl) -> FaultSpec:
    """The fault options of a sim:// URL (their seed defaults to the URL's seed)."""
    url = DeviceUrl.parse(url)
    return _fault_spec(url, parse_sim_url(url)[1])


def _fault_spec(url: DeviceUrl, options: dict[str, str]) -> FaultSpec:
    faults = {k: v for k, v in url.options if k in FAULT_OPTIONS}
    try:
        seed = int(options.get("seed", "0"))
    except ValueError:
        seed = 0
    return parse_fault_options(faults, url.text, seed)


def check_url(url: DeviceUrl) -> None:
    """The material and the options of a sim:// URL."""
    parse_sim_faults(url)


def open_url(url: DeviceUrl) -> Link:
    """Launch fin-sim for a sim:// URL and open its pseudo-terminal (through the fault link if faults are asked)."""
    material, options = parse_sim_url(url)
    spec = _fault_spec(url, options)
    return open_with_faults(url.text, spec, lambda: SimLink(url.text, material, options))


def wait_closed(link: Link, timeout: float = 5.0) -> None:
    """For tests: waits until a SimLink's process has exited."""
    proc = link.process
    deadline = time.monotonic() + timeout
    while proc is not None and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
