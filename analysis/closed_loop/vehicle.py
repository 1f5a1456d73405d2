"""Surge dynamics of a small fin-driven vehicle: (m + m_a) dv/dt = n_fins T - 1/2 rho C_D A |v| v."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class VehicleParams:
    """Surge-model parameters. Every number is a guess for a ~0.6 m, 12 kg fin-driven UUV (the paper gives none).

    Form of the model: Fossen, Handbook of Marine Craft Hydrodynamics and Motion Control (2011), ch. 6 (surge with
    added mass and quadratic damping). Added mass: a prolate spheroid of length/diameter ~4 has k11 ~0.08
    (Newman, Marine Hydrodynamics (1977), sec. 4.13); 0.1 here allows for fins and appendages (guess).
    Drag coefficient 0.3 on the frontal area of a 0.19 m diameter body: a streamlined body with appendages (guess).
    """

    mass_kg: float = 12.0
    added_mass_coefficient: float = 0.1
    water_density_kg_m3: float = 1000.0
    drag_coefficient: float = 0.3
    frontal_area_m2: float = 0.028
    n_fins: int = 1

    @property
    def effective_mass_kg(self) -> float:
        """m + m_a."""
        return self.mass_kg * (1.0 + self.added_mass_coefficient)

    @property
    def drag_gain(self) -> float:
        """1/2 rho C_D A, N per (m/s)^2."""
        return 0.5 * self.water_density_kg_m3 * self.drag_coefficient * self.frontal_area_m2

    def drag_n(self, speed_m_s: float) -> float:
        """Drag force opposing the motion (N), positive for positive speed."""
        return self.drag_gain * abs(speed_m_s) * speed_m_s


DEFAULT_VEHICLE = VehicleParams()


@dataclass(frozen=True)
class VehicleState:
    """Position (m) and surge speed (m/s) at time t (s)."""

    t_s: float = 0.0
    position_m: float = 0.0
    speed_m_s: float = 0.0


def step(params: VehicleParams, state: VehicleState, thrust_n: float, duration_s: float,
         max_dt_s: float = 0.01) -> VehicleState:
    """Advance the vehicle by `duration_s` under a constant per-fin thrust (one flap cycle's mean), RK4 substeps."""
    n = max(1, int(round(duration_s / max_dt_s + 0.4999)))
    h = duration_s / n
    x, v = state.position_m, state.speed_m_s
    force = params.n_fins * thrust_n
    m = params.effective_mass_kg

    def acc(speed: float) -> float:
        return (force - params.drag_n(speed)) / m

    for _ in range(n):
        k1v, k1x = acc(v), v
        k2v, k2x = acc(v + 0.5 * h * k1v), v + 0.5 * h * k1v
        k3v, k3x = acc(v + 0.5 * h * k2v), v + 0.5 * h * k2v
        k4v, k4x = acc(v + h * k3v), v + h * k3v
        v += h * (k1v + 2 * k2v + 2 * k3v + k4v) / 6.0
        x += h * (k1x + 2 * k2x + 2 * k3x + k4x) / 6.0
    return VehicleState(state.t_s + duration_s, x, v)
