"""Vogel and Peukert's master curve fitted to synthetic impact outcomes with known parameters."""

from __future__ import annotations

import numpy as np
import pytest

from wrapper.statistics.impact_curves import fit_master_curve, vogel_peukert, why_not_fitted


def test_curve_form():
    s = vogel_peukert(np.array([50.0, 100.0, 200.0, 1e6]), f_mat=0.5, w_min=100.0, size=8e-3)
    assert s[0] == 0.0 and s[1] == 0.0
    assert s[2] == pytest.approx(1 - np.exp(-0.5 * 8e-3 * 100.0))
    assert s[3] == pytest.approx(1.0)


def test_fit_recovers_known_parameters_within_its_intervals():
    rng = np.random.default_rng(3)
    f_mat, w_min, size = 0.8, 150.0, 8e-3  # kg/(J m), J/kg, m
    levels = np.array([50, 100, 200, 300, 500, 800, 1200, 2000, 3200.0])
    w = np.repeat(levels, 60)
    broken = rng.random(len(w)) < vogel_peukert(w, f_mat, w_min, size)
    curve = fit_master_curve(w, broken, size, resamples=200, rng=np.random.default_rng(1))
    assert curve is not None and curve.n_runs == len(w)
    assert curve.f_mat == pytest.approx(f_mat, rel=0.25)
    assert curve.w_min == pytest.approx(w_min, abs=60.0)
    assert curve.f_mat_interval[0] <= f_mat <= curve.f_mat_interval[1]
    assert curve.w_min_interval[0] <= w_min <= curve.w_min_interval[1]
    # The fitted probabilities follow the observed shares per level.
    observed = np.array([broken[w == lv].mean() for lv in levels])
    assert np.max(np.abs(curve.probability(levels) - observed)) < 0.2


def test_no_fit_where_the_runs_do_not_determine_it():
    from wrapper.statistics.impact_curves import why_not_fitted

    w = np.array([10.0, 20.0, 30.0, 30.0])
    for broken, reason in (([True] * 4, "all broken"), ([False] * 4, "none broken"),
                           ([False, False, True, True], "separate")):
        assert fit_master_curve(w, np.array(broken), 8e-3) is None
        assert reason in why_not_fitted(w, np.array(broken))
    assert why_not_fitted(w, np.array([False, True, False, True])) is None


def test_outcomes_overlapping_at_one_energy_do_not_determine_the_curve():
    # None broken at 100 J/kg, half at 200, all at 300: the likelihood grows without bound
    # as W_m,min -> 200 from below and f_Mat -> infinity, so no fit is reported.
    w = np.repeat([100.0, 200.0, 300.0], 4)
    broken = np.array([False] * 4 + [True, False, True, False] + [True] * 4)
    reason = why_not_fitted(w, broken)
    assert reason is not None and "overlap only at 200 J/kg" in reason and "above 100 J/kg" in reason
    assert fit_master_curve(w, broken, 8e-3) is None
    # one more mixed level determines it again
    w2 = np.repeat([100.0, 200.0, 250.0, 300.0], 4)
    broken2 = np.concatenate([broken[:8], [True, True, True, False], broken[8:]])
    assert why_not_fitted(w2, broken2) is None
    assert fit_master_curve(w2, broken2, 8e-3, resamples=50) is not None
