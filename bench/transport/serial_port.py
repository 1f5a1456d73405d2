"""Serial ports and pyserial URLs (loop://, spy://, socket://...): the real fin controller over USB."""

from __future__ import annotations

from pathlib import Path

import serial

from bench.transport.base import Link, TransportError
from bench.transport.url import DeviceUrl


class SerialLink(Link):
    """A pyserial port (a device path or a pyserial URL), with the URL it was opened from."""

    def __init__(self, url: str, port: str | None = None, timeout: float = 0.1) -> None:
        self.url = url
        try:
            self._ser = serial.serial_for_url(port or url, baudrate=1_000_000, timeout=timeout)
        except (serial.SerialException, ValueError) as exc:
            raise TransportError(f"cannot open {port or url}: {exc}") from None

    @property
    def timeout(self) -> float | None:
        return self._ser.timeout

    @timeout.setter
    def timeout(self, value: float | None) -> None:
        self._ser.timeout = value

    @property
    def in_waiting(self) -> int:
        return self._ser.in_waiting

    def read(self, size: int = 1) -> bytes:
        return self._ser.read(size)

    def write(self, data: bytes) -> int | None:
        return self._ser.write(data)

    def close(self) -> None:
        self._ser.close()


def check_url(url: DeviceUrl) -> None:
    """A plain device path must exist (pyserial URLs such as loop:// or socket:// are checked when opened)."""
    if not url.scheme and url.target.startswith("/") and not Path(url.target).exists():
        raise TransportError(f"no serial port {url}: is the fin controller plugged in and powered? "
                             "`finbench ports` lists the ports there are")


def open_url(url: DeviceUrl) -> SerialLink:
    """Open a serial device path or pyserial URL (pyserial parses its own URLs from the text)."""
    return SerialLink(url.text)
