"""The search's feasible set and risk terms: trained directions, the validity domain, kappa, the spread limit and
the power ceiling, for every algorithm, on the analytic fin with a spread and a domain of known shape."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from analysis.inverse import ALGORITHMS, Selector, Weights
from analysis.inverse.check import random_cases as _random_cases
from analysis.inverse.forward import AnalyticModel, reachable_thrust
from analysis.inverse.risk import Z90, NoFeasibleGait, Risk, pessimistic


def random_cases(seed: int, n: int) -> list[tuple[np.ndarray, float, np.ndarray]]:
    """(current gait (either direction), target, weights) of n random decisions."""
    c = _random_cases(seed, n)
    return list(zip(c.current, c.target, c.weights, strict=True))


class Domain:
    """Trained on forward gaits with stroke <= 45 deg (a validity domain of known shape)."""

    known = True
    directions = (0,)
    threshold = 1.0

    def inside(self, gaits: np.ndarray) -> np.ndarray:
        g = np.atleast_2d(gaits)
        return (g[:, 1] <= 45.0) & (g[:, 4] == 0)

    def distance(self, gaits: np.ndarray) -> np.ndarray:
        return np.maximum(np.atleast_2d(gaits)[:, 1] - 45.0, 0.0)


class SpreadModel:
    """The analytic fin with a calibrated-looking sigma that grows with stroke and frequency."""

    def __init__(self, validity: Domain | None = None) -> None:
        self.base = AnalyticModel("pdms-1-10")
        self.validity = validity

    def predict(self, gaits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.base.predict(gaits)

    def predict_sigma(self, gaits: np.ndarray):  # type: ignore[no-untyped-def]
        g = np.atleast_2d(gaits)
        t, p = self.base.predict(g)
        sigma_t = 0.01 + 0.2 * (g[:, 1] / 55.0) ** 2 * (g[:, 0] / 2.0)
        return t, p, sigma_t, 0.1 * p


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_forward_only_models_never_get_a_backward_gait_and_stay_in_their_domain(algorithm: str) -> None:
    sel = Selector(SpreadModel(Domain()), algorithm)
    for current, target, weights in random_cases(3, 60):  # current gaits of both directions
        res = sel.select(current, abs(target), Weights(*weights))
        assert res.gait[4] == 0 and res.gait[1] <= 45.0 + 1e-9 and res.inside


def test_without_a_domain_the_same_requests_do_pick_outside_it() -> None:
    """The check above can fail: unrestricted, the search goes past stroke 45 for strong requests."""
    sel = Selector(SpreadModel(None), "gps")
    res = sel.select(np.array([1.5, 30, 25, 0, 0]), 3.0, Weights(1, 0, 0))
    assert res.gait[1] > 45.0


def test_reachable_thrust_is_the_domains() -> None:
    lo_all, hi_all = reachable_thrust(AnalyticModel("pdms-1-10"))
    lo, hi = reachable_thrust(Selector(SpreadModel(Domain()), "gps").model)
    assert lo_all < -0.1 and lo >= -1e-9  # forward-only: no backward thrust to brake with
    assert hi < hi_all


def test_kappa_trades_thrust_error_for_lower_spread() -> None:
    cases = [(c, abs(t), Weights(1.0, 0.0, 0.0)) for c, t, _ in random_cases(5, 40)]
    plain, risky = Selector(SpreadModel(), "gps"), Selector(SpreadModel(), "gps", risk=Risk(kappa=2.0))
    s0 = [plain.select(c, t, w) for c, t, w in cases]
    s1 = [risky.select(c, t, w) for c, t, w in cases]
    assert np.mean([r.thrust_sigma_n for r in s1]) < 0.8 * np.mean([r.thrust_sigma_n for r in s0])
    # the reported losses are the model's, without the risk term
    for r, (_, t, _) in zip(s1, cases, strict=True):
        assert r.loss_thrust == pytest.approx(abs(t - r.thrust_n))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_no_chosen_gait_has_its_power_upper_bound_over_the_ceiling(algorithm: str) -> None:
    sel = Selector(SpreadModel(), algorithm, risk=Risk(max_power_w=1.0))
    free = Selector(SpreadModel(), algorithm)
    over_free = 0
    for current, target, weights in random_cases(11, 60):
        res = sel.select(current, target, Weights(*weights))
        assert res.power_w + Z90 * res.power_sigma_w <= 1.0 + 1e-9
        r0 = free.select(current, target, Weights(*weights))
        over_free += r0.power_w + Z90 * r0.power_sigma_w > 1.0
    assert over_free > 0  # the ceiling did bind


def test_the_spread_limit_excludes_uncertain_gaits() -> None:
    sel = Selector(SpreadModel(), "gps", risk=Risk(max_spread_n=0.05))
    res = sel.select(np.array([1.0, 20, 20, 0, 0]), 3.0, Weights(1, 0, 0))
    assert res.thrust_sigma_n <= 0.05


def test_a_ceiling_nothing_meets_is_one_clear_error() -> None:
    sel = Selector(SpreadModel(), "gps", risk=Risk(max_power_w=0.001))
    with pytest.raises(NoFeasibleGait, match="power upper bound <= 0.001 W"):
        sel.select(np.array([1.0, 20, 20, 0, 0]), 0.5, Weights(0.8, 0, 0.2))


@pytest.mark.parametrize("bad", [dict(kappa=-1.0), dict(max_power_w=0.0), dict(max_spread_n=-0.1),
                                 dict(kappa=float("nan"))])
def test_bad_risk_settings_are_refused(bad: dict) -> None:
    with pytest.raises(ValueError):
        Risk(**bad)


@given(st.floats(-3, 3), st.floats(0, 1), st.floats(-3, 3))
def test_pessimistic_thrust_adds_the_penalty_to_the_thrust_error(thrust: float, penalty: float,
                                                                 target: float) -> None:
    t = pessimistic(np.array([thrust]), np.array([penalty]), target)[0]
    assert abs(target - t) == pytest.approx(abs(target - thrust) + penalty, abs=1e-9)


def test_the_brute_force_reference_searches_the_same_feasible_set() -> None:
    from analysis.inverse.brute import BruteForce

    brute = BruteForce(SpreadModel(Domain()))
    gait, loss = brute.optimum(np.array([1.5, 30, 25, 0, 1]), 3.0, Weights(1, 0, 0))
    assert gait[4] == 0 and gait[1] <= 45.0 and np.isfinite(loss)
    free, _ = BruteForce(SpreadModel(None)).optimum(np.array([1.5, 30, 25, 0, 1]), 3.0, Weights(1, 0, 0))
    assert free[1] > 45.0  # unrestricted, the optimum lies outside that domain


@pytest.mark.parametrize("kappa", [0.0, 2.0])
def test_gps_describes_its_pick_from_its_own_calls(kappa: float) -> None:
    """A model whose sigma follows the gait (an ensemble) is described from the search's own model calls: the
    reported means and sigmas are the model's for the chosen gait, and no describing call is made (Hooke-Jeeves,
    whose moves do not carry descriptions, still makes it)."""
    model = SpreadModel()
    calls = {"n": 0, "last": 0}
    real, real_mean = model.predict_sigma, model.predict

    def counted(gaits):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        calls["last"] = len(np.atleast_2d(gaits))
        return real(gaits)

    def counted_mean(gaits):  # type: ignore[no-untyped-def]
        calls["n"] += 1
        calls["last"] = len(np.atleast_2d(gaits))
        return real_mean(gaits)

    model.predict_sigma, model.predict = counted, counted_mean  # type: ignore[method-assign]
    gps, hj = Selector(model, "gps", risk=Risk(kappa=kappa)), Selector(model, "hooke-jeeves", risk=Risk(kappa=kappa))
    for current, target, weights in random_cases(21, 30):
        for sel, extra in ((gps, 0), (hj, 1)):
            calls["n"] = 0
            res = sel.select(current, target, Weights(*weights))
            assert calls["n"] == res.model_calls  # every call counted, the describing one included
            if extra:
                assert calls["last"] == 1  # Hooke-Jeeves: the describing call, the chosen gait alone
            else:
                assert calls["last"] > 1  # GPS: the last call was a poll
            t, p, st, sp = real(res.gait[None])
            assert (res.thrust_n, res.power_w) == pytest.approx((t[0], p[0]), rel=1e-9, abs=1e-12)
            assert (res.thrust_sigma_n, res.power_sigma_w) == pytest.approx((st[0], sp[0]), rel=1e-9, abs=1e-12)
            assert res.loss_thrust == pytest.approx(abs(target - t[0]))
        assert res.model_calls >= 1 + extra
