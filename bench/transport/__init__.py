"""Device URLs -> byte links: the only Python package that opens ports (DESIGN rule 1); one module per scheme.

URLs (DESIGN rule 4):
  /dev/ttyACM0, COM3, or any pyserial URL (loop://, spy://...)    a real fin controller     (serial_port.py)
  sim://MATERIAL?seed=S&speed=X                                      fin-sim on a pty          (sim.py)
  replay://RECORDING                                                 a recording as the device (replay.py)
  can://INTERFACE/CHANNEL?node=N                                     the controller over CAN    (can.py)
  qemu://MATERIAL?seed=S                                             the Cortex-M image + plant in QEMU (qemu.py)
A URL's text is parsed once, into a bench.transport.url.DeviceUrl (scheme, target, options, text), which callers
hand along; `check_url` and `open_link` take either. Each scheme module defines `open_url(url: DeviceUrl) -> Link`
and may define `check_url(url: DeviceUrl)` (what can be checked before a run creates anything: the URL's form, a
recording's or a port's existence); it is imported only when its scheme is used. What a link can do (lockstep
pacing, a child process, a shared CAN bus) is declared on bench.transport.base.Link, with defaults.
"""

from __future__ import annotations

import importlib

from bench.transport.base import Link, TransportError
from bench.transport.serial_port import SerialLink
from bench.transport.sim import SimLink, SimProcess, fin_sim_path, parse_sim_url, sim_materials, wait_closed
from bench.transport.url import DeviceUrl

#: URL scheme -> module with open_url(url); "" is a plain serial device path
SCHEME_MODULES = {
    "": "bench.transport.serial_port",
    "loop": "bench.transport.serial_port",
    "spy": "bench.transport.serial_port",
    "socket": "bench.transport.serial_port",
    "rfc2217": "bench.transport.serial_port",
    "hwgrep": "bench.transport.serial_port",
    "alt": "bench.transport.serial_port",
    "sim": "bench.transport.sim",
    "replay": "bench.transport.replay",
    "can": "bench.transport.can",
    "qemu": "bench.transport.qemu",
}
SCHEMES = ("serial path", "sim://", "replay://", "can://", "qemu://")

__all__ = [
    "DeviceUrl", "Link", "SerialLink", "SimLink", "SimProcess", "TransportError", "check_url", "device_key",
    "fin_sim_path", "neutral_options", "open_link", "parse_sim_url", "sim_materials", "wait_closed",
]


def check_url(url: str | DeviceUrl) -> None:
    """Checks a device URL without opening it (a one-line TransportError naming the problem and the fix)."""
    url = DeviceUrl.parse(url)
    check = getattr(_scheme_module(url), "check_url", None)
    if check is not None:
        check(url)


def neutral_options(url: str | DeviceUrl) -> frozenset[str]:
    """The options of a URL's scheme that change no data (pacing, injected link faults): its module's
    NEUTRAL_OPTIONS, none where it names none."""
    return frozenset(getattr(_scheme_module(DeviceUrl.parse(url)), "NEUTRAL_OPTIONS", ()))


def device_key(url: str | DeviceUrl) -> tuple[str, str, frozenset[tuple[str, str]]]:
    """What names the device and its data in a URL: scheme, target and the options that are not neutral. Two URLs
    with the same key reach the same device with the same data (`finbench resume` accepts either)."""
    url = DeviceUrl.parse(url)
    return url.data_key(neutral_options(url))


def open_link(url: str | DeviceUrl) -> Link:
    """Opens the byte link a device URL names; a one-line TransportError for an unknown or unavailable scheme."""
    url = DeviceUrl.parse(url)
    return _scheme_module(url).open_url(url)


def _scheme_module(url: DeviceUrl):  # type: ignore[no-untyped-def]
    scheme = url.scheme
    module_name = SCHEME_MODULES.get(scheme)
    if module_name is None:
        raise TransportError(f"unknown device URL scheme '{scheme}://' in {url} (valid: {', '.join(SCHEMES)})")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        raise TransportError(f"{scheme}:// is not available in this build: {url}") from None
    return module
