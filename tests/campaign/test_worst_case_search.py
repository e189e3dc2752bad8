"""benchmarks/worst_case_search.py: the bounded compass search, the relaxation of a failing point, the
starts, and U -> g through the campaign engine on a known limit state (issue 31, the shipped design's
support is compact: is g > 0 on all of it?)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import tests.oracles.rare_cases as rv  # noqa: E402
import worst_case_search as wc  # noqa: E402
from mc.campaign.api import CampaignOptions  # noqa: E402
from mc.campaign.fake import LimitStateRunner  # noqa: E402
from mc.campaign.rare import RareError, StandardSpace  # noqa: E402


def _batch(fun):
    def f(U):
        return np.array([fun(u) for u in np.atleast_2d(U)])

    return f


def test_compass_search_finds_an_interior_minimum_and_a_corner():
    c = np.array([0.3, 0.7, 0.55, 0.1])
    r = wc.compass_search(_batch(lambda u: float(((u - c) ** 2).sum())), np.full(4, 0.5), 0.2, 1 / 256, 5000, log=None)
    assert np.abs(r["x"] - c).max() <= 1 / 128  # within the last step of the minimum
    lin = np.array([1.0, -2.0, 0.5, -0.1])
    r = wc.compass_search(_batch(lambda u: float(lin @ u)), np.full(4, 0.5), 0.2, 1 / 64, 5000, log=None)
    assert r["g"] == pytest.approx(lin @ (lin < 0), abs=1e-12)  # the plane's lowest corner, exactly on the cube
    assert r["history"][-1]["calls"] == r["calls"]
    s = wc.compass_search(_batch(lambda u: float(lin @ u) + 0.5), np.full(4, 0.5), 0.2, 1 / 64, 5000, None, 0.0)
    assert s["g"] <= 0 and s["calls"] < r["calls"]  # stops at its first failing point


def test_compass_search_stays_in_the_cube_and_within_its_budget():
    seen = []

    def f(U):
        seen.append(np.atleast_2d(U))
        return -np.atleast_2d(U).sum(axis=1) * 10  # pushes every coordinate out of the cube

    r = wc.compass_search(f, np.full(6, 0.9), 0.3, 1e-3, 40, log=None)
    U = np.vstack(seen)
    assert U.min() >= 0.0 and U.max() <= 1.0
    assert r["calls"] == len(U) <= 40


def test_relax_failure_shortens_a_failing_point_and_stays_failing():
    """Linear g = beta - a.z (|a| = 1): every failing z has |z| >= beta; the relaxed point fails and is
    much shorter than the start, and a passing start is returned as it is."""
    a = np.array([0.8, 0.6, 0.0, 0.0, 0.0])
    beta = 2.0
    f = _batch(lambda z: beta - float(a @ z))
    z0 = np.array([6.0, 6.0, -6.0, 6.0, 6.0])
    r = wc.relax_failure(f, z0, 2000, log=None)
    assert r["g"] <= 0 and f(r["z"][None, :])[0] <= 0
    assert beta <= np.linalg.norm(r["z"]) < 0.5 * np.linalg.norm(z0)
    assert np.abs(r["z"][2:]).max() <= 0.05  # the coordinates g does not depend on go to the median
    p = wc.relax_failure(f, np.zeros(5), 100, log=None)
    assert p["calls"] == 1 and p["g"] == beta


def test_starts_and_regression_corner():
    rng = np.random.default_rng(3)
    U = rng.random((400, 3))
    g = 1.0 + U @ np.array([0.5, -0.3, 0.01])
    corner, r2 = wc.regression_corner(U, g)
    assert corner.tolist() == [0.0, 1.0, 0.0] and r2 == pytest.approx(1.0, abs=1e-12)
    assert wc.starts_from_calls(U, g, 0, 0.5) == []
    idx = wc.starts_from_calls(U, g, 3, 0.5)
    assert idx[0] == int(np.argmin(g)) and len(idx) == 3
    assert all(np.linalg.norm(U[i] - U[j]) >= 0.5 for i in idx for j in idx if i < j)


def test_rows_from_unit_is_rows_of_the_normal_point_and_refuses_outside_the_cube():
    sp = rv.spec()
    space = StandardSpace(sp)
    Z = np.random.default_rng(1).standard_normal((5, space.dim))
    a, b = space.rows(Z), space.rows_from_unit(stats.norm.cdf(Z @ space.L.T))
    assert np.allclose(a.to_numpy(), b.to_numpy(), rtol=1e-14, atol=0)
    with pytest.raises(RareError, match=r"in \[0, 1\]"):
        space.rows_from_unit(np.full((1, space.dim), 1.5))


def test_calls_go_through_the_engine_with_the_limit_state_of_mc_rare(tmp_path):
    """U -> g through given-row campaigns: g is the known linear limit state / 30 (alpha_bounded's margin)."""
    sp = rv.spec()
    runner = LimitStateRunner.for_spec(sp, "linear", 3.0)
    space = StandardSpace(sp)
    calls = wc._Calls(space, sp, tmp_path, CampaignOptions(jobs=1, history="none"), rv.margins_fn(), runner)
    Z = np.random.default_rng(2).standard_normal((4, space.dim))
    g = calls(space.unit(Z))
    exact = (3.0 - Z.sum(axis=1) / math.sqrt(space.dim)) / 30.0
    assert np.allclose(g, exact, rtol=1e-9, atol=1e-12)
    assert (tmp_path / "calls" / "0000").is_dir()
    assert wc._worst_row(calls)["g"] == pytest.approx(exact.min(), rel=1e-9)
