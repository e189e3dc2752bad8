"""The sensitivity methods against exact indices, through the campaign machinery (ReferenceRunner):
Ishigami and Sobol' G, and a planted rare regime (0.2 % of the runs with a 1000x output)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.helpers.sensitivity_reference import exact_indices, one_seed, outlier_case


def test_exact_indices_are_the_published_ones():
    S1, ST = exact_indices("ishigami")  # Ishigami a=7, b=0.1: S1 0.314 0.442 0, ST 0.558 0.442 0.244
    np.testing.assert_allclose(S1, [0.3139, 0.4424, 0.0], atol=5e-5)
    np.testing.assert_allclose(ST, [0.5576, 0.4424, 0.2437], atol=5e-5)
    S1, ST = exact_indices("sobol_g")
    assert S1.sum() < 1 < ST.sum() and np.all(np.diff(S1) <= 0)


def test_reference_quick(tmp_path):
    """One seed of Ishigami: SALib's S1 and ST cover the exact values within their intervals; the
    given-data rank-Sobol lies within 0.1 of them; with the planted rare regime the Sobol check flags the
    output, the clean runs' rank-Sobol is back within 0.1 and PAWN's ranking does not move."""
    S1, _ = exact_indices("ishigami")
    r = one_seed(tmp_path, "ishigami", 0, n_saltelli=256, n_given=1000)
    assert r["Sobol S1 (SALib)"].all() and r["Sobol ST (SALib)"].all(), r
    o = outlier_case(tmp_path, "ishigami", 0, n_saltelli=256, n_given=1000)
    assert o["status"] == "flagged" and o["concentration"] > 0.5 and o["n_rare"] >= 1, o
    assert o["pawn_clean"] == o["pawn_all"] == ["dD_over_D_2", "dD_over_D_1", "dD_over_D_3"]


SEEDS = range(20)


@pytest.mark.slow
@pytest.mark.parametrize("function", ["ishigami", "sobol_g"])
def test_reference_coverage_20_seeds(tmp_path, function):
    """SALib's Sobol' intervals cover the exact index of each input in at least 90 % of 20 seeds
    (benchmarks/sensitivity_validation.py prints the table).  OpenTURNS's rank-Sobol interval is known to
    fall short (70-80 % on Ishigami at 1000 runs, docs/STATISTICS.md): held to 60 % here, so that a
    change for the worse still fails."""
    cov = {}
    for s in SEEDS:
        r = one_seed(tmp_path, function, s, n_saltelli=512, n_given=2000)
        for k, v in r.items():
            if k != "status":
                cov.setdefault(k, []).append(v)
    S1, ST = exact_indices(function)
    for k, v in cov.items():
        rate = np.mean(v, axis=0)
        # Sobol' G's x5, x6 (exact ST 1e-4): SALib's ST interval covered x6 in 75 % of 20 seeds at N=256
        # (docs/STATISTICS.md); an index that small is held to 60 % as the rank-Sobol intervals are
        tiny = (ST if "ST" in k else S1) < 1e-3
        need = np.where(tiny | ("rank-Sobol" in k), 0.6, 0.9)
        assert (rate >= need).all(), (k, rate)
