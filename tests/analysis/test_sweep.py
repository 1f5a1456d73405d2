"""The paper's request sets, the weight simplex, and a sweep that resumes to the same results."""

from __future__ import annotations

import json

import numpy as np
import pytest

from analysis.sweep import (
    SweepSpec,
    chunks,
    headline,
    read_results,
    request_set,
    request_summary,
    run_sweep,
    weight_grid,
)


def test_weight_grid_is_the_simplex_in_005_steps():
    w = weight_grid(0.05)
    assert w.shape == (231, 3)
    assert np.all(w >= 0) and np.allclose(w.sum(axis=1), 1.0, atol=1e-12)
    assert len({tuple(r) for r in w}) == 231
    assert any(np.allclose(r, (0.8, 0.0, 0.2)) for r in w) and any(np.allclose(r, (1.0, 0.0, 0.0)) for r in w)


def test_request_sets_are_seeded_and_bounded():
    r = request_set("random", 7)
    assert len(r) == 1010 and np.array_equal(r, request_set("random", 7))
    assert np.abs(r).max() <= 1.2
    n = request_summary(request_set("normal", 7)[10:])
    # truncated N(0.5, 0.594) on [-1.2, 1.2]: mean ~0.37, sd ~0.48, ~20 % below zero (the paper: 0.39, 0.47, 20.4 %)
    assert 0.3 < n["mean"] < 0.45 and 0.42 < n["sd"] < 0.53 and 15 < n["pct_below_0"] < 27
    with pytest.raises(ValueError, match="random"):
        request_set("uniform", 1)


SPEC = SweepSpec(materials=("rigid",), request_sets=("normal",), weight_step=0.25, chunk_weights=4,
                 requests_drawn=25)


def test_sweep_resumes_to_the_same_results(tmp_path):
    full = run_sweep(SPEC, tmp_path / "full", progress=False)
    assert len(full) == 15 and len(chunks(SPEC)) == 4
    part = tmp_path / "part"
    first = run_sweep(SPEC, part, limit=2, progress=False)
    assert len(first) == 8
    with (part / "results.jsonl").open("a") as fh:  # a worker killed while writing its line
        fh.write('{"key": "torn')
    again = run_sweep(SPEC, part, progress=False)
    assert again == full
    assert len(read_results(part / "results.jsonl")) == 4


def test_parallel_sweep_matches_serial(tmp_path):
    serial = run_sweep(SPEC, tmp_path / "a", jobs=1, progress=False)
    parallel = run_sweep(SPEC, tmp_path / "b", jobs=2, progress=False)
    assert sorted(map(json.dumps, serial)) == sorted(map(json.dumps, parallel))


def test_headline_compares_the_two_weightings(tmp_path):
    rows = run_sweep(SweepSpec(materials=("rigid",), request_sets=("normal",), weight_step=0.2, chunk_weights=21,
                               requests_drawn=40), tmp_path, progress=False)
    h = headline(rows)["rigid/normal"]
    assert h["power_saved_w"] > 0  # weighting power saves power ...
    assert h["thrust_loss_added_n"] > 0  # ... at the price of thrust accuracy


def test_a_resume_with_other_settings_is_refused_and_changes_nothing(tmp_path):
    from dataclasses import replace

    from analysis.inverse.risk import Risk
    from analysis.sweep import SweepError

    out = tmp_path / "sw"
    first = run_sweep(SPEC, out, limit=2, progress=False)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    for other, named in ((replace(SPEC, seed=7), "--seed 2025 -> 7"),
                         (replace(SPEC, chunk_weights=5), "--chunk 4 -> 5"),
                         (replace(SPEC, materials=("rigid", "pdms-1-10")), "--materials rigid -> rigid,pdms-1-10"),
                         (replace(SPEC, risk=Risk(max_power_w=2.0)), "--max-power inf -> 2.0")):
        with pytest.raises(SweepError, match="holds a sweep with other settings") as err:
            run_sweep(other, out, progress=False)
        assert named in str(err.value) and "give a new --out" in str(err.value)
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # spec.json and results untouched
    again = run_sweep(SPEC, out, progress=False)  # the same settings still resume
    assert again[:len(first)] == first and len(again) == 15


def test_results_of_other_settings_without_a_spec_are_refused(tmp_path):
    from dataclasses import replace

    from analysis.sweep import SweepError

    out = tmp_path / "sw"
    run_sweep(SPEC, out, limit=1, progress=False)
    (out / "spec.json").unlink()
    with pytest.raises(SweepError, match="other sweep settings"):
        run_sweep(replace(SPEC, seed=7), out, progress=False)
    assert not (out / "spec.json").exists()


def test_a_chunk_of_no_weights_is_refused():
    from dataclasses import replace

    with pytest.raises(ValueError, match="--chunk must be at least 1"):
        replace(SPEC, chunk_weights=0)


def test_a_power_ceiling_on_a_model_without_intervals_is_noted_and_kappa_refused():
    from dataclasses import replace

    from analysis.inverse.risk import Risk
    from analysis.sweep import SweepError, check_models

    notes = check_models(replace(SPEC, risk=Risk(max_power_w=2.0)))
    assert len(notes) == 1 and "analytic (rigid) has no prediction intervals" in notes[0]
    assert "judged on the predicted mean power" in notes[0]
    assert check_models(SPEC) == []
    with pytest.raises(SweepError, match="need a model with prediction intervals; analytic \\(rigid\\) has none"):
        check_models(replace(SPEC, risk=Risk(kappa=1.0)))
