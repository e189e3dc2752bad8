"""Clopper-Pearson under the campaign's design: the simulated coverage of the upper bound stays at its
nominal level for Latin hypercube campaigns (the default design) and random ones, for threshold outputs."""

from __future__ import annotations

import numpy as np

from mc.analysis.stats import Convergence, _design_units, cp_coverage, coverage_ok, cp_upper


def test_lhs_units_are_stratified():
    U = _design_units("lhs", 3, 50, 4, np.random.default_rng(1))
    for r in range(3):
        for j in range(4):
            assert sorted(np.floor(U[r, :, j] * 50).astype(int)) == list(range(50))


def test_clopper_pearson_keeps_coverage_under_lhs():
    rows = cp_coverage(800, "lhs", rates=(0.005, 0.02), dim=5, reps=600, seed=11)
    assert coverage_ok(rows, 0.95)
    # stratification does not inflate the variance of the failure count (Owen 1997: <= n/(n-1) of i.i.d.)
    assert all(r["var_ratio"] < 1.25 for r in rows)
    ctrl = cp_coverage(800, "random", rates=(0.02,), dim=5, reps=600, seed=12)
    assert coverage_ok(ctrl, 0.95) and all(0.75 < r["var_ratio"] < 1.3 for r in ctrl)


def test_convergence_bounds_are_the_prefix_bounds():
    fail = np.zeros(1000, bool)
    fail[[10, 500, 900]] = True
    c = Convergence(fail, {"x": np.linspace(1, 0, 1000)}, allowed=0.01, confidence=0.95)
    assert c.n[-1] == 1000 and c.upper[-1] == cp_upper(3, 1000, 0.95)
    j = list(c.n).index(c.n[c.n >= 501][0])
    assert c.rate[j] == 2 / c.n[j]
    assert np.isclose(c.margins["x"][-1], np.percentile(np.linspace(1, 0, 1000), 0.1))
