"""`finbench ports`: list serial ports (pyserial list_ports) with their USB identity, and name the likely fin
controller.

Per port: the device path, VID:PID, the USB serial number, the description, and its stable /dev/serial/by-id path
(Linux; the name udev derives from the USB serial number, unchanged after a replug, unlike /dev/ttyACM0 -> ACM1).
A campaign resumed on another port of the same controller is accepted by its INFO identity (docs/campaign.md).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import click

BY_ID = Path("/dev/serial/by-id")  #: udev's stable names (Linux)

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


def by_id_links(directory: Path = BY_ID) -> dict[str, str]:
    """Device path -> its /dev/serial/by-id link ({} where there is none, e.g. macOS, Windows)."""
    out: dict[str, str] = {}
    try:
        links = sorted(directory.iterdir())
    except OSError:
        return out
    for link in links:
        try:
            out.setdefault(os.path.realpath(link), str(link))
        except OSError:
            continue
    return out


def rows(found: list[Any], links: dict[str, str]) -> list[dict[str, str]]:
    """One row per port: path, VID:PID, serial number, description, by-id path, hint."""
    out = []
    for p in sorted(found, key=lambda p: p.device):
        out.append({
            "port": p.device, "vidpid": f"{p.vid:04x}:{p.pid:04x}" if p.vid is not None else "-",
            "serial": p.serial_number or "-", "description": p.description or "-",
            "by_id": links.get(os.path.realpath(p.device), links.get(p.device, "")), "hint": hint(p),
        })
    return out


def likely_line(table: list[dict[str, str]]) -> str:
    """The "likely fin controller" line: the first port with a hint, and the path to give --device."""
    best = [r for r in table if r["hint"].startswith("likely")] or [r for r in table if r["hint"]]
    if not best:
        return ("likely fin controller: none recognised (no known USB vendor or CDC device); check the cable and "
                "the controller's power")
    r = best[0]
    serial = f", serial {r['serial']}" if r["serial"] != "-" else ""
    stable = (f"; use --device {r['by_id']} (its by-id path stays the same after a replug)" if r["by_id"]
              else f"; use --device {r['port']}")
    more = f" ({len(best) - 1} more candidate(s) above)" if len(best) > 1 else ""
    return f"likely fin controller: {r['port']} ({r['hint']}{serial}){stable}{more}"


@click.command()
def ports() -> None:
    """List serial ports with VID:PID, USB serial number and /dev/serial/by-id path; the likely fin controller is
    named on the last line."""
    from serial.tools import list_ports

    found = list(list_ports.comports())
    if not found:
        click.echo("no serial ports found; is the controller plugged in? (for the simulated bench use "
                   "--device sim://pdms-1-10)")
        return
    table = rows(found, by_id_links())
    width = max(20, *(len(r["port"]) for r in table))
    serial_width = max(14, *(len(r["serial"]) for r in table))
    click.echo(f"{'PORT':{width}} {'VID:PID':9} {'SERIAL':{serial_width}} DESCRIPTION")
    for r in table:
        note = f"   <- {r['hint']}" if r["hint"] else ""
        click.echo(f"{r['port']:{width}} {r['vidpid']:9} {r['serial']:{serial_width}} {r['description']}{note}")
        if r["by_id"]:
            click.echo(f"{'':{width}} by-id: {r['by_id']}")
    click.echo(likely_line(table))
