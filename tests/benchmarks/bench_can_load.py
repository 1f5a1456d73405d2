"""Prints CAN frames/s and bus load at 1 kHz sampling for one and two fins, classic 1 Mbit/s vs CAN FD 1/5 Mbit/s."""

from __future__ import annotations

import numpy as np

from protocol import can
from protocol import messages as m


def classic_bits(n: int) -> float:
    """Extended data frame: 67 bits of overhead + 8n data, plus worst-case-ish stuffing (1 per 5 of 34+8n+...)."""
    body = 54 + 8 * n  # stuffable part: SOF..CRC of an extended frame
    return 67 + 8 * n + body / 5 * 0.5  # about half the worst-case stuff bits on random data


def fd_bits(n: int, nominal: float, data: float) -> float:
    """Extended FD frame with bit-rate switch: arbitration phase at nominal, data phase (data + CRC-21) at data."""
    arb = 1 + 29 + 5 + 3 + 10  # SOF, id, flags, BRS/ESI region, ACK/EOF/IFS share
    dat = 4 + 8 * n + (26 if n > 16 else 22) + 4
    return arb / nominal + dat * 1.1 / data


def main() -> None:
    """Figures for docs/protocol.md section 7."""
    block = m.Samples(0, 0, 1000, np.zeros(40, m.SAMPLE_DTYPE))
    blocks_s = 1000 / 40
    for nodes in (1, 2):
        cl = can.segment_message(block, 0, 1)
        fd = can.segment_message(block, 0, 1, fd=True)
        cl_rate = len(cl) * blocks_s * nodes
        fd_rate = len(fd) * blocks_s * nodes
        cl_load = sum(classic_bits(len(f.data)) for f in cl) * blocks_s * nodes / 1e6
        fd_load = sum(fd_bits(len(f.data), 1e6, 5e6) for f in fd) * blocks_s * nodes
        print(f"{nodes} node(s): classic {cl_rate:.0f} frames/s, load {cl_load:.0%} of 1 Mbit/s; "
              f"FD {fd_rate:.0f} frames/s, load {fd_load:.1%} (1 Mbit/s arbitration, 5 Mbit/s data)")


if __name__ == "__main__":
    main()
