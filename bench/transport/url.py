"""A device URL parsed once into a value (scheme, target, options, the text) that is handed along to every user.

`DeviceUrl.parse(text)` is the only place a device URL's text is split (urllib.parse); the scheme modules read the
parsed value. Two URLs are equal when their scheme, target and options are, whatever the options' order:
`sim://rigid?seed=1&speed=max` equals `sim://rigid?speed=max&seed=1`. `finbench resume` compares `device_key`s:
scheme, target and the options that change the data (each scheme module names the others, e.g. `speed`, in its
NEUTRAL_OPTIONS: bench.transport.device_key), then the device's own identity (INFO device_id and firmware build).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from urllib.parse import parse_qsl, urlsplit

from bench.transport.base import TransportError


@dataclass(frozen=True, eq=False)
class DeviceUrl:
    """A parsed device URL.

    scheme: "" for a plain serial device path (/dev/ttyACM0, COM3), else the URL's scheme (sim, replay, can, loop...);
    target: what the scheme opens (a material, a recording path, INTERFACE/CHANNEL, a port: the URL's host and path
    as written); options: the query's key=value pairs in the order written (a repeated key keeps its last value);
    text: the URL as given (recordings, journals and messages show it).
    """

    text: str
    scheme: str
    target: str
    options: tuple[tuple[str, str], ...] = ()

    @classmethod
    def parse(cls, url: str | DeviceUrl) -> DeviceUrl:
        """The parsed value of a device URL (a DeviceUrl is returned as it is); one-line TransportError if malformed."""
        if isinstance(url, DeviceUrl):
            return url
        if "://" not in url:
            return cls(url, "", url)
        try:
            parts = urlsplit(url)
        except ValueError as exc:
            raise TransportError(f"malformed device URL {url}: {exc}") from None
        options = dict(parse_qsl(parts.query, keep_blank_values=True))
        return cls(url, parts.scheme, parts.netloc + parts.path, tuple(options.items()))

    def option(self, key: str, default: str | None = None) -> str | None:
        """The value of one option, or `default`."""
        return dict(self.options).get(key, default)

    def data_key(self, neutral: Iterable[str] = ()) -> tuple[str, str, frozenset[tuple[str, str]]]:
        """(scheme, target, options) without the `neutral` options (those that change no data, such as speed)."""
        skip = set(neutral)
        return self.scheme, self.target, frozenset((k, v) for k, v in self.options if k not in skip)

    def changed_options(self, other: DeviceUrl) -> list[str]:
        """The option names whose values differ between two URLs (present in one only counts), sorted."""
        a, b = dict(self.options), dict(other.options)
        return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))

    def _key(self) -> tuple[str, str, frozenset[tuple[str, str]]]:
        return self.scheme, self.target, frozenset(self.options)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, DeviceUrl) and self._key() == other._key()

    def __hash__(self) -> int:
        return hash(self._key())

    def __str__(self) -> str:
        return self.text
