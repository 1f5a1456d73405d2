"""`finbench ports`: list serial ports (pyserial list_ports) and hint at the likely fin controller."""

from __future__ import annotations

from typing import Any

import click

#: USB vendor ids of boards the fin controller runs on (ST, Teensy/PJRC, Raspberry Pi, Arduino, Adafruit, Espressif)
LIKELY_VIDS = {0x0483: "STMicroelectronics", 0x16C0: "PJRC Teensy", 0x2E8A: "Raspberry Pi", 0x2341: "Arduino",
               0x239A: "Adafruit", 0x303A: "Espressif"}


def hint(port: Any) -> str:
    """Why a port looks like the fin controller, or ""."""
    if port.vid in LIKELY_VIDS:
        return f"likely the fin controller ({LIKELY_VIDS[port.vid]} USB device)"
    if "ACM" in port.device or "usbmodem" in port.device:
        return "USB CDC device: possibly the fin controller"
    return ""


@click.command()
def ports() -> None:
    """List serial ports; the likely fin controller is marked."""
    from serial.tools import list_ports

    found = sorted(list_ports.comports(), key=lambda p: p.device)
    if not found:
        click.echo("no serial ports found; is the controller plugged in? (for the simulated bench use "
                   "--device sim://pdms-1-10)")
        return
    for p in found:
        vidpid = f"{p.vid:04x}:{p.pid:04x}" if p.vid is not None else "-"
        note = hint(p)
        click.echo(f"{p.device:20} {vidpid:10} {p.description or ''}" + (f"   <- {note}" if note else ""))
