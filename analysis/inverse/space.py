"""The inverse search's feasible set: gait limits, Eq. 1's attainable region, forward and backward gaits."""

from __future__ import annotations

import numpy as np

from domain.attainable import attainable, limits
from domain.gait import BACKWARD, FORWARD
from domain.tables import LOWER, UPPER

#: how far inside Eq. 1's strict inequalities a projected gait is placed (deg)
EDGE_MARGIN_DEG = 1e-6


def stroke_limit(frequency_hz: np.ndarray) -> np.ndarray:
    """Largest commanded stroke amplitude (deg) inside Eq. 1 and the box at this frequency."""
    return np.minimum(UPPER[1], limits(frequency_hz)[0] - EDGE_MARGIN_DEG)


def pitch_limit(frequency_hz: np.ndarray) -> np.ndarray:
    """Largest commanded pitch amplitude (deg) inside Eq. 1 and the box at this frequency."""
    return np.minimum(UPPER[2], limits(frequency_hz)[1] - EDGE_MARGIN_DEG)


def project(kin: np.ndarray) -> np.ndarray:
    """Project kinematics (..., 4) onto the feasible set: clip to the box, then clip the amplitudes to Eq. 1.

    Clipping the amplitude at the frequency's limit keeps the frequency, so a poll step along +frequency at the
    attainable edge slides along the edge (the stroke drops with it) instead of being rejected.
    """
    out = np.clip(kin, LOWER, UPPER)
    out[..., 1] = np.minimum(out[..., 1], stroke_limit(out[..., 0]))
    out[..., 2] = np.minimum(out[..., 2], pitch_limit(out[..., 0]))
    return out


def project_stencil(centre: np.ndarray, step: np.ndarray) -> np.ndarray:
    """The 3^4 stencil around feasible centres (M, 4): candidates (M, 81, 4), row sum((o_j + 1) 3^j) for the
    offsets o in {-1, 0, +1}^4 times `step` (M, 4), each coordinate's move made in column order with `project`
    after it: the points a coordinate-by-coordinate walk (Hooke-Jeeves' exploration) reaches.

    Closed form of those projections: the frequency moves first and the amplitudes are cut to its limits; each
    amplitude then moves and is clipped to [0, its limit]; the offset is clipped to the box.
    """
    m = len(centre)
    o = np.array([-1.0, 0.0, 1.0])
    f = np.clip(centre[:, 0:1] + step[:, 0:1] * o, LOWER[0], UPPER[0])  # (M, o_0)
    out = np.empty((m, 3, 3, 3, 3, 4))  # axes o_3, o_2, o_1, o_0
    out[..., 0] = f[:, None, None, None, :]
    out[..., 1] = _amplitude(centre[:, 1:2], step[:, 1:2] * o, stroke_limit(f), LOWER[1])[:, None, None, :, :]
    out[..., 2] = _amplitude(centre[:, 2:3], step[:, 2:3] * o, pitch_limit(f), LOWER[2])[:, None, :, None, :]
    out[..., 3] = np.clip(centre[:, 3:4] + step[:, 3:4] * o, LOWER[3], UPPER[3])[:, :, None, None, None]
    return out.reshape(m, 81, 4)


def _amplitude(a0: np.ndarray, moves: np.ndarray, limit: np.ndarray, low: float) -> np.ndarray:
    """An amplitude (M, 1) cut to the limits (M, o_0) of the moved frequency, then moved (M, o_j) and clipped to
    [low, limit]: (M, o_j, o_0)."""
    a = np.minimum(a0, limit)[:, None, :] + moves[:, :, None]
    np.maximum(a, low, out=a)
    np.minimum(a, limit[:, None, :], out=a)
    return a


def feasible(gaits: np.ndarray) -> np.ndarray:
    """Whether each gait (N, 5) is inside the box, Eq. 1 and has direction 0 or 1."""
    g = np.atleast_2d(gaits)
    box = np.all((g[:, :4] >= LOWER - 1e-12) & (g[:, :4] <= UPPER + 1e-12), axis=1)
    return box & attainable(g[:, 0], g[:, 1], g[:, 2]) & np.isin(g[:, 4], (FORWARD, BACKWARD))


def make_gaits(kin: np.ndarray, direction: np.ndarray | int) -> np.ndarray:
    """Gait array (N, 5) from kinematics (N, 4) and a direction (scalar or (N,))."""
    kin = np.atleast_2d(kin)
    out = np.empty((kin.shape[0], 5))  # np.column_stack costs ~5x this on the search's small batches
    out[:, :4] = kin
    out[:, 4] = direction
    return out


def sample_feasible(rng: np.random.Generator, n: int) -> np.ndarray:
    """n kinematics (n, 4) drawn uniformly in the frequency, then uniformly below each amplitude limit."""
    f = rng.uniform(LOWER[0], UPPER[0], n)
    s = rng.uniform(0.0, 1.0, n) * stroke_limit(f)
    p = rng.uniform(0.0, 1.0, n) * pitch_limit(f)
    o = rng.uniform(LOWER[3], UPPER[3], n)
    return np.column_stack([f, s, p, o])


def coarse_table(per_axis: tuple[int, int, int, int] = (6, 8, 8, 4)) -> np.ndarray:
    """Feasible kinematics (M, 4) on a coarse lattice: amplitudes as fractions of their limit at each frequency.

    The GPS search step ranks these by loss using predictions computed once per model (no model call per decision).
    """
    nf, ns, npi, no = per_axis
    f = np.linspace(LOWER[0], UPPER[0], nf)
    frac_s = np.linspace(0.0, 1.0, ns)
    frac_p = np.linspace(0.0, 1.0, npi)
    o = np.linspace(LOWER[3], UPPER[3], no)
    ff, ss, pp, oo = np.meshgrid(f, frac_s, frac_p, o, indexing="ij")
    ff, ss, pp, oo = (a.ravel() for a in (ff, ss, pp, oo))
    return np.column_stack([ff, ss * stroke_limit(ff), pp * pitch_limit(ff), oo])
