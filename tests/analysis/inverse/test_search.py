"""Every algorithm finds the analytic model's known optima, respects Eq. 1 and flaps backwards when asked to."""

from __future__ import annotations

import numpy as np
import pytest

from analysis.inverse import ALGORITHMS, Selector, Weights
from analysis.inverse.check import random_cases
from analysis.inverse.forward import AnalyticModel, CountingModel
from analysis.inverse.space import feasible, stroke_limit
from domain.attainable import limits

CURRENT = np.array([1.25, 30.0, 20.0, 0.0, 0.0])


@pytest.fixture(scope="module", params=ALGORITHMS)
def selector(request, analytic) -> Selector:
    return Selector(analytic, request.param)


def test_pure_smoothness_keeps_the_current_gait(selector):
    res = selector.select(CURRENT, 0.9, Weights(0.0, 1.0, 0.0))
    assert res.gait == pytest.approx(CURRENT)
    assert res.loss == pytest.approx(0.0, abs=1e-12)


def test_pure_power_finds_the_idle_gait(selector):
    # power = 0.05 + 0.02 f + (amplitude terms >= 0): minimum 0.05 + 0.02 * 0.75 = 0.065 W at zero amplitudes
    res = selector.select(CURRENT, 0.9, Weights(0.0, 0.0, 1.0))
    assert res.power_w == pytest.approx(0.065, abs=2e-4)
    assert res.gait[0] == pytest.approx(0.75, abs=0.01)


def test_pure_thrust_meets_an_attainable_request(selector):
    res = selector.select(CURRENT, 0.6, Weights(1.0, 0.0, 0.0))
    assert abs(res.thrust_n - 0.6) < 2e-3


@pytest.mark.parametrize("algorithm", [
    "gps", "monte-carlo", "hooke-jeeves",  # HJ with its table start (the default)
    pytest.param("hooke-jeeves-classic", marks=pytest.mark.xfail(
        strict=True, reason="classic HJ (current gait and twin only) stalls on Eq. 1's oblique stroke edge "
                            "(needs a joint f/stroke move)")),
])
def test_an_unreachable_request_gets_the_maximum_thrust(algorithm, analytic):
    # the maximum lies on Eq. 1's stroke edge: scan it finely (pitch and offset at their best for each f)
    f = np.linspace(0.75, 2.0, 5001)
    edge = np.column_stack([f, stroke_limit(f), np.minimum(35.0, limits(f)[1] - 1e-6), np.full_like(f, -22.5),
                            np.zeros_like(f)])
    t_max = analytic.predict(edge)[0].max()
    if algorithm == "hooke-jeeves-classic":
        from analysis.inverse import SearchConfig

        sel = Selector(analytic, "hooke-jeeves", config=SearchConfig(hj_table_starts=0, mesh_init=0.5, mesh_min=0.01,
                                                                     hj_iterations=40))
    else:
        sel = Selector(analytic, algorithm)
    res = sel.select(CURRENT, 5.0, Weights(1.0, 0.0, 0.0))
    assert res.thrust_n >= 0.995 * t_max


def test_a_negative_request_picks_a_backward_gait(selector):
    res = selector.select(CURRENT, -0.4, Weights(0.9, 0.05, 0.05))
    assert res.gait[4] == 1.0
    assert res.thrust_n < -0.3


def test_the_attainable_region_is_never_left(selector):
    cases = random_cases(11, 40)
    gaits = np.array([selector.select(cases.current[i], cases.target[i], Weights(*cases.weights[i]), i).gait
                      for i in range(40)])
    assert feasible(gaits).all()


def test_candidates_reach_the_model_in_batches(analytic):
    counting = CountingModel(analytic)
    sel = Selector(counting, "gps")
    counting.calls = counting.gaits = 0
    res = sel.select(CURRENT, 0.5, Weights(0.8, 0.0, 0.2))
    assert res.model_calls == counting.calls
    assert counting.gaits / counting.calls > 8  # several starts x 8 poll directions per call
    assert res.evaluations == counting.gaits


def test_batch_and_single_decisions_agree(analytic):
    sel = Selector(analytic, "gps")
    cases = random_cases(3, 6)
    batch = sel.select_batch(cases.current, cases.target, cases.weights)
    single = [sel.select(cases.current[i], cases.target[i], Weights(*cases.weights[i])).loss for i in range(6)]
    assert batch.loss == pytest.approx(single, rel=1e-12)


def test_monte_carlo_is_reproducible_from_its_seed(analytic):
    sel = Selector(analytic, "monte-carlo")
    a = sel.select(CURRENT, 0.5, Weights(0.8, 0.0, 0.2), seed=4)
    b = sel.select(CURRENT, 0.5, Weights(0.8, 0.0, 0.2), seed=4)
    assert a.gait == pytest.approx(b.gait)


def test_unknown_algorithm_is_refused(analytic):
    with pytest.raises(ValueError, match="gps"):
        Selector(analytic, "simplex")


def test_eta_objective_trades_thrust_error_against_power():
    sel = Selector(AnalyticModel("rigid"), "gps", objective="eta")
    res = sel.select(CURRENT, 0.5, Weights(1.0, 0.0, 0.0))
    assert abs(res.thrust_n - 0.5) < 2e-3


def test_lockstep_batches_with_one_target_agree_with_single_decisions(analytic):
    # the sweep's batches share the request: the table ranking then computes L_T once (a different code path)
    sel = Selector(analytic, "gps")
    cases = random_cases(5, 8)
    target = np.full(8, 0.45)
    batch = sel.select_batch(cases.current, target, cases.weights)
    single = [sel.select(cases.current[i], 0.45, Weights(*cases.weights[i])).loss for i in range(8)]
    assert batch.loss == pytest.approx(single, rel=1e-6)


def test_gps_uses_few_model_calls_and_evaluations(analytic):
    counting = CountingModel(analytic)
    sel = Selector(counting, "gps")
    cases = random_cases(8, 30)
    counting.calls = counting.gaits = 0
    for i in range(30):
        sel.select(cases.current[i], cases.target[i], Weights(*cases.weights[i]))
    assert counting.calls <= 30 * sel.config.max_polls
    assert counting.gaits / 30 < 200  # the latency budget (docs/inverse.md): ~90 gaits, ~2.4 calls per decision


def test_gps_refuses_a_search_without_polls(analytic):
    from analysis.inverse import SearchConfig

    with pytest.raises(ValueError, match="max_polls"):
        Selector(analytic, "gps", config=SearchConfig(max_polls=0))


def test_single_thread_blas_keeps_numpy_working():
    from analysis.inverse.threads import single_thread_blas

    assert single_thread_blas() >= 0
    a = np.arange(12.0).reshape(3, 4)
    assert (a @ a.T)[0, 0] == pytest.approx(14.0)


def test_large_batches_are_deduplicated_for_expensive_models(analytic):
    class Expensive(CountingModel):
        dedupe_batches = True

    plain, expensive = CountingModel(analytic), Expensive(analytic)
    cases = random_cases(9, 40)
    target = np.full(40, 0.3)  # lockstep: many decisions poll from the same table start
    a = Selector(plain, "gps").select_batch(cases.current, target, cases.weights)
    b = Selector(expensive, "gps").select_batch(cases.current, target, cases.weights)
    assert b.loss == pytest.approx(a.loss, rel=1e-12)
    assert b.evaluations < a.evaluations


def test_stencil_and_sequential_hooke_jeeves_choose_the_same_gaits(analytic):
    from analysis.inverse import SearchConfig

    cases = random_cases(12, 60)
    counted = {}
    gaits = {}
    for mode in ("stencil", "sequential"):
        counting = CountingModel(analytic)
        sel = Selector(counting, "hooke-jeeves", config=SearchConfig(hj_exploration=mode, hj_iterations=3))
        assert sel.hj_exploration == mode
        counting.calls = 0
        gaits[mode] = np.array([sel.select(cases.current[i], cases.target[i], Weights(*cases.weights[i])).gait
                                for i in range(60)])
        counted[mode] = counting.calls
    assert np.allclose(gaits["stencil"], gaits["sequential"], rtol=0, atol=1e-9)
    assert counted["stencil"] == 60 * (1 + 3)  # the starts, then one call per iteration (all three run)
    assert counted["sequential"] > 2 * counted["stencil"]


@pytest.mark.parametrize("objective", ["thrust", "eta"])
def test_both_hooke_jeeves_forms_agree_on_batches(objective, analytic):
    from analysis.inverse import SearchConfig

    cases = random_cases(13, 40)
    out = [Selector(analytic, "hooke-jeeves", objective=objective,
                    config=SearchConfig(hj_exploration=mode, hj_iterations=4, hj_table_starts=ts))
           .select_batch(cases.current, cases.target, cases.weights).gait
           for ts in (1, 0) for mode in ("stencil", "sequential")]
    assert np.allclose(out[0], out[1], rtol=0, atol=1e-9)  # with the table starts
    assert np.allclose(out[2], out[3], rtol=0, atol=1e-9)  # without


def test_pruning_keeps_searching_when_the_best_loss_is_negative(analytic):
    from analysis.inverse import SearchConfig

    class NegativePower:
        """Predicts 1 W less than the analytic model (some DNNs predict negative power for idle gaits)."""

        def predict(self, gaits):
            t, p = analytic.predict(gaits)
            return t, p - 1.0

    no_pruning = SearchConfig(hj_prune=np.inf, gps_prune=np.inf)
    for algorithm in ALGORITHMS:
        res = Selector(NegativePower(), algorithm).select(CURRENT, 0.6, Weights(0.9, 0.0, 0.1))
        ref = Selector(NegativePower(), algorithm, config=no_pruning).select(CURRENT, 0.6, Weights(0.9, 0.0, 0.1))
        assert res.loss < 0.0, algorithm
        assert res.model_calls > 1, algorithm  # the starts were not all pruned away
        assert res.loss <= ref.loss + 1e-9, algorithm


def test_hooke_jeeves_picks_its_exploration_by_the_model_cost(analytic):
    from analysis.inverse import SearchConfig

    class Expensive(CountingModel):
        dedupe_batches = True  # the LSTM's flag: cost grows with the batch

    assert Selector(analytic, "hooke-jeeves").hj_exploration == "stencil"
    assert Selector(Expensive(analytic), "hooke-jeeves").hj_exploration == "sequential"
    with pytest.raises(ValueError, match="hj_exploration"):
        Selector(analytic, "hooke-jeeves", config=SearchConfig(hj_exploration="diagonal"))


def test_monte_carlo_without_the_table_searches_from_uniform_samples(analytic):
    from analysis.inverse import SearchConfig

    counting = CountingModel(analytic)
    sel = Selector(counting, "monte-carlo", config=SearchConfig(mc_table_starts=0, mc_global=64, mc_rounds=4))
    assert sel.table is None
    counting.calls = 0
    res = sel.select(CURRENT, 0.6, Weights(1.0, 0.0, 0.0), seed=3)
    assert counting.calls == 5  # the uniform phase (current gait and twin scored in it) + 4 rounds
    assert abs(res.thrust_n - 0.6) < 0.02
    assert feasible(res.gait[None]).all()


class _Holes:
    """The analytic model with NaN predictions above 1.5 Hz (a broken model file)."""

    def __init__(self, model):
        self.model = model

    def predict(self, gaits):
        t, p = self.model.predict(gaits)
        hole = np.asarray(gaits)[:, 0] > 1.5
        return np.where(hole, np.nan, t), np.where(hole, np.nan, p)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_model_that_predicts_nan_is_refused_with_the_fix(algorithm, analytic):
    with pytest.raises(ValueError, match=r"non-finite thrust or power for \d+ of .* retrain"):
        Selector(_Holes(analytic), algorithm)


class _Far(_Holes):
    """The same holes with absurd but finite predictions: their losses are huge, as NaN's +inf should be."""

    def predict(self, gaits):
        t, p = self.model.predict(gaits)
        hole = np.asarray(gaits)[:, 0] > 1.5
        return np.where(hole, 1e6, t), np.where(hole, 1e6, p)


@pytest.mark.parametrize("algorithm", ALGORITHMS[1:])
def test_without_the_table_a_nan_prediction_scores_as_infinitely_bad(algorithm, analytic):
    from analysis.inverse import SearchConfig

    cfg = SearchConfig(hj_table_starts=0, mc_table_starts=0, mc_global=64)
    start = np.array([1.4, 30.0, 20.0, 0.0, 0.0])
    res = {}
    for name, model in (("holes", _Holes(analytic)), ("far", _Far(analytic))):
        sel = Selector(model, algorithm, config=cfg)
        assert sel.table is None
        res[name] = sel.select(start, 2.0, Weights(1.0, 0.0, 0.0), seed=1)
    assert np.isfinite(res["holes"].loss) and res["holes"].gait[0] <= 1.5
    assert res["holes"].gait == pytest.approx(res["far"].gait, abs=1e-12)
    assert res["holes"].loss == pytest.approx(res["far"].loss, rel=1e-12)


def test_non_finite_predictions_score_plus_infinity():
    from analysis.inverse.gps import point_loss

    const = np.zeros((3, 13))
    const[:, 9] = const[:, 11] = 0.5  # w_T, w_P
    loss = point_loss("thrust", const, np.zeros((3, 4)), np.array([np.nan, 0.2, 0.1]),
                      np.array([1.0, -np.inf, 1.0]))
    assert loss[0] == np.inf and loss[1] == np.inf and np.isfinite(loss[2])


def test_dropped_starts_by_relative_loss_and_by_count():
    from analysis.inverse.gps import dropped_starts

    loss = np.array([[1.0, 1.04, 1.2, 1.01],    # 5 %: 1.2 dropped; keep 2: 1.04 dropped too
                     [-1.0, -0.97, -0.5, 2.0],  # negative best: -0.97 is within 5 % of |-1|, -0.5 is not
                     [0.3, 0.3, 0.3, 0.3]])     # ties: the earlier starts are kept
    assert dropped_starts(loss, 0.05, 4).tolist() == [[False, False, True, False], [False, False, True, True],
                                                       [False] * 4]
    assert dropped_starts(loss, 0.05, 2).tolist() == [[False, True, True, False], [False, False, True, True],
                                                       [False, False, True, True]]
    assert not dropped_starts(loss, np.inf, 4).any()


def test_the_cli_warns_when_the_chosen_gait_has_negative_predicted_power(monkeypatch, analytic):
    from click.testing import CliRunner

    import analysis.inverse.forward as forward
    from bench.cli import main

    class NegativePower:
        def predict(self, gaits):
            t, p = analytic.predict(gaits)
            return t, p - 1.0

    monkeypatch.setattr(forward, "load_forward_model", lambda spec, material, family: NegativePower())
    res = CliRunner().invoke(main, ["inverse", "analytic", "--current", "1.25,30,20,0", "--target", "0.1",
                                    "--weights", "0,0,1", "--family", "linear", "--json"])
    assert res.exit_code == 0, res.output
    assert "warning: the linear model predicts negative power" in res.stderr
    assert '"predicted_power_w": -0.9' in res.stdout
