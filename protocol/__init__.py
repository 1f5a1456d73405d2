"""finbench wire protocol: generated message classes, COBS/CRC framing and a resynchronising stream decoder.

Names are loaded lazily so that the code generator (protocol.codegen) runs even while messages.py is stale.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "Frame": "protocol.framing",
    "FrameDecoder": "protocol.framing",
    "FrameEncoder": "protocol.framing",
    "FrameError": "protocol.framing",
    "encode_frame": "protocol.framing",
    "encode_message": "protocol.framing",
    "BY_NAME": "protocol.messages",
    "BY_TYPE": "protocol.messages",
    "LIMITS": "protocol.messages",
    "PROTOCOL_MAJOR": "protocol.messages",
    "PROTOCOL_MINOR": "protocol.messages",
    "PayloadError": "protocol.messages",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'protocol' has no attribute {name!r}")
    return getattr(importlib.import_module(module), name)
