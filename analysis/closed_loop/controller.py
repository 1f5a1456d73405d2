"""Missions (speed or position profiles) and the cascaded position/speed controller giving a thrust per cycle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from analysis.closed_loop.vehicle import VehicleParams, VehicleState

#: the largest speed (m/s) a speed mission may ask: far beyond what a fin's thrust holds (a few tenths of a m/s), so
#: a larger one is a typo (1e308, a value in mm/s) that would only saturate every thrust request
MAX_MISSION_SPEED_M_S = 10.0


@dataclass(frozen=True)
class Mission:
    """A piecewise-linear reference in time: kind 'speed' (m/s) or 'position' (m), knots (t_s, value)."""

    kind: str
    times_s: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in ("speed", "position"):
            raise ValueError(f"mission kind must be 'speed' or 'position', got {self.kind!r}")
        if len(self.times_s) != len(self.values) or not self.times_s:
            raise ValueError("a mission needs as many times as values, at least one")
        if not all(np.isfinite(v) for v in (*self.times_s, *self.values)):
            raise ValueError(f"mission times and values must be finite numbers, got {self.times_s}, {self.values}")
        if self.kind == "speed" and any(abs(v) > MAX_MISSION_SPEED_M_S for v in self.values):
            raise ValueError(f"a speed mission must keep |speed| <= {MAX_MISSION_SPEED_M_S:g} m/s (a fin's thrust "
                             f"holds a few tenths of a m/s), got {max(self.values, key=abs):g}")
        if any(b <= a for a, b in zip(self.times_s, self.times_s[1:], strict=False)):
            raise ValueError(f"mission times must increase, got {self.times_s}")

    @classmethod
    def parse(cls, text: str) -> Mission:
        """'speed:0.2' (constant) or 'position:0:0,30:2,60:2' (t:value knots)."""
        kind, _, rest = text.partition(":")
        try:
            if ":" not in rest:
                times, values = (0.0,), (float(rest),)
            else:
                knots = [tuple(float(v) for v in k.split(":")) for k in rest.split(",")]
                if any(len(k) != 2 for k in knots):
                    raise ValueError
                times, values = tuple(k[0] for k in knots), tuple(k[1] for k in knots)
        except ValueError:
            raise ValueError(f"mission must look like 'speed:0.2' or 'position:0:0,30:2', got {text!r}") from None
        if not all(np.isfinite(v) for v in (*times, *values)):
            raise ValueError(f"mission {text!r}: its times and values must be finite numbers")
        return cls(kind, times, values)

    def reference(self, t_s: float) -> tuple[float, float]:
        """(value, slope) of the reference at t (held constant outside the knots)."""
        t, v = np.asarray(self.times_s), np.asarray(self.values)
        value = float(np.interp(t_s, t, v))
        i = int(np.searchsorted(t, t_s, side="right"))
        slope = 0.0 if i == 0 or i == len(t) else float((v[i] - v[i - 1]) / (t[i] - t[i - 1]))
        return value, slope


@dataclass(frozen=True)
class ControllerGains:
    """Speed-loop bandwidth (1/s), position-loop gain (1/s), speed limit of the position loop (m/s), thrust range.

    The thrust range should be what the fin can deliver (reachable_thrust): a request beyond it only teaches the
    inverse that idling is as good as trying (with w_P > 0 it then idles).

    Guesses: a speed-loop time constant of 1 s is a few flap cycles; the position loop is 3-4x slower.
    """

    speed_bandwidth_per_s: float = 1.0
    position_gain_per_s: float = 0.3
    max_speed_m_s: float = 0.4
    max_thrust_n: float = 1.2
    min_thrust_n: float = -1.2


DEFAULT_GAINS = ControllerGains()


def thrust_request(mission: Mission, state: VehicleState, vehicle: VehicleParams,
                   gains: ControllerGains | None = None) -> float:
    """Per-fin thrust request (N) for the next cycle: drag and inertia feed-forward plus speed feedback.

    A position mission wraps a proportional position loop around the speed loop.
    """
    gains = gains or DEFAULT_GAINS
    ref, slope = mission.reference(state.t_s)
    if mission.kind == "position":
        v_ref = float(np.clip(slope + gains.position_gain_per_s * (ref - state.position_m),
                              -gains.max_speed_m_s, gains.max_speed_m_s))
        a_ref = 0.0
    else:
        v_ref, a_ref = ref, slope
    m = vehicle.effective_mass_kg
    force = vehicle.drag_n(v_ref) + m * a_ref + m * gains.speed_bandwidth_per_s * (v_ref - state.speed_m_s)
    return float(np.clip(force / vehicle.n_fins, gains.min_thrust_n, gains.max_thrust_n))
