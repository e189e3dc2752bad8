"""mc rare: the standard-space map, the engine path (given-row campaigns, resume, rerun bit for bit), the
error messages, and the validation on known limit states (a reduced table here, the full one slow)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats


import tests.oracles.rare_cases as rv  # noqa: E402
from mc.campaign import execute  # noqa: E402
from mc.campaign.api import CampaignOptions, compare_rerun, rerun  # noqa: E402
from mc.campaign.fake import LimitStateBatches, LimitStateRunner, beta_for, exact_pf  # noqa: E402
from mc.campaign.rare import DirectBatches, RareError, RareSettings, StandardSpace, estimate, run_rare  # noqa: E402
from mc.campaign.spec import parse_spec  # noqa: E402


def _runner(kind="linear", p=1e-3, curvature=0.0):
    sp = rv.spec()
    return sp, LimitStateRunner.for_spec(sp, kind, beta_for(kind, p, 10, curvature), curvature)


def test_exact_pf_against_crude_monte_carlo():
    """The parabolic p_f by quadrature against 1e6 crude draws each (binomial 4-sigma band)."""
    rng = np.random.default_rng(7)
    for c in (0.3, -0.1):
        b = beta_for("parabolic", 3e-3, 10, c)
        Z = rng.standard_normal((1_000_000, 10))
        k = int((b - Z[:, 0] + 0.5 * c * (Z[:, 1:] ** 2).sum(1) < 0).sum())
        p = exact_pf("parabolic", b, 10, c)
        assert abs(k - p * len(Z)) < 4 * math.sqrt(p * len(Z))
    assert exact_pf("two_sided", 3.0, 10) == pytest.approx(2 * stats.norm.sf(3.0), rel=1e-12)


def test_standard_space_is_the_specs_inverse_cdf():
    """u = Phi(L z) through the spec's own marginals and truncations; rank correlation as a Gaussian copula."""
    sp = parse_spec(
        'base = "paper_table"\n[params]\n'
        'masses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }\n'
        't_e_s = { dist = "uniform", half_width = 1.0 }\n'
        '[[correlation]]\na = "masses_kg_1"\nb = "masses_kg_2"\nrho = 0.6\n'
    )
    space = StandardSpace(sp)
    assert space.dim == 4
    med = space.rows(np.zeros((1, 4)))
    assert med["masses_kg_1"].iloc[0] == pytest.approx(sp.base.masses_kg[0], rel=1e-12)
    assert med["t_e_s"].iloc[0] == pytest.approx(sp.base.t_e_s, rel=1e-12)
    z = np.array([[2.5, 0.0, -1.0, 0.7]])
    x = space.rows(z)
    m = sp.params[0].comps[2]
    assert x["masses_kg_3"].iloc[0] == pytest.approx(m.ppf(stats.norm.cdf([-1.0]))[0], rel=1e-14)
    Z = np.random.default_rng(1).standard_normal((20000, 4))
    X = space.rows(Z)
    rho = stats.spearmanr(X["masses_kg_1"], X["masses_kg_2"]).statistic
    assert rho == pytest.approx(0.6, abs=0.02)


def test_three_paths_same_estimate_and_rerun(tmp_path):
    """Vector, in-process runner and engine give the same margins, hence the same estimate; a call of a
    batch campaign is rerun bit for bit; a second run with --resume keeps every batch."""
    sp, r = _runner("linear", 1e-3)
    st = RareSettings("ce-is", 1500, seed=4, per_level=300)
    margins = rv.margins_fn()
    a = estimate(sp, margins, st, LimitStateBatches(r))
    b = estimate(sp, margins, st, DirectBatches(sp, r))
    c = run_rare(sp, tmp_path / "r", margins, st, CampaignOptions(history="none"), runner=r)
    assert a.status == b.status == c.status == "converged"
    assert a.p_f == b.p_f == c.p_f and a.cov == c.cov and a.n_calls == c.n_calls
    d = json.loads((tmp_path / "r" / "rare.json").read_text())
    assert {"p_f", "cov", "ci95", "n_calls", "method"} <= set(d) and len(d["ci95"]) == 2
    assert d["ci95"][0] < d["p_f"] < d["ci95"][1]
    batch = tmp_path / "r" / "calls" / "0001"
    man = json.loads((batch / "manifest.json").read_text())
    assert man["design"] == "given" and man["n_runs"] == 300
    row, out = rerun(batch, 17, runner=r)
    assert compare_rerun(row, out) == []
    again = run_rare(sp, tmp_path / "r", margins, st, CampaignOptions(history="none"), runner=r, resume=True)
    assert again.p_f == c.p_f
    with pytest.raises(RareError, match="already holds"):
        run_rare(sp, tmp_path / "r", margins, st, runner=r)
    with pytest.raises(RareError, match="seed"):
        run_rare(sp, tmp_path / "r", margins, RareSettings("ce-is", 1500, seed=5, per_level=300), runner=r, resume=True)


def test_budget_too_small_for_one_level(tmp_path, capsys):
    from mc.cli import main

    spec = tmp_path / "ls.toml"
    spec.write_text(rv.SPEC)
    out = tmp_path / "o"
    rc = main(["rare", str(spec), "--method", "subset", "--max-runs", "500", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "--max-runs 500 is smaller than one level of subset (1000 calls" in err
    assert not out.exists()


def test_no_failure_states_the_bound(tmp_path, monkeypatch, capsys):
    """A model that never fails: crude MC states the zero-failure bound of the calls made; subset runs
    out of budget and says how far it got and the bound of its iid first level."""
    from mc.cli import main

    sp = rv.spec()
    r = LimitStateRunner.for_spec(sp, "linear", 40.0)
    monkeypatch.setattr(execute.SimulatorRunner, "__call__", lambda self, case: r(case))
    spec = tmp_path / "ls.toml"
    spec.write_text(rv.SPEC)
    rc = main(
        [
            "rare",
            str(spec),
            "--method",
            "mc",
            "--max-runs",
            "600",
            "--per-level",
            "300",
            "--out",
            str(tmp_path / "m"),
            "--no-report",
        ]
    )
    text = capsys.readouterr().out
    assert rc == 0 and "no call failed in 600: p_f <= 4.980e-03 (one-sided 95 %, the calls made)" in text
    d = json.loads((tmp_path / "m" / "rare.json").read_text())
    assert d["status"] == "no_failure" and d["p_f_upper"] == pytest.approx(1 - 0.05 ** (1 / 600))
    reqs = tmp_path / "alpha.toml"  # only alpha_bounded: a g that keeps decreasing, never below 0
    text = (Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml").read_text()
    head, *checks = text.split("\n[[check]]\n")
    reqs.write_text(head + "".join("\n[[check]]\n" + c for c in checks if 'name = "alpha_bounded"' in c))
    args = ["--method", "subset", "--max-runs", "500", "--per-level", "200", "--requirements", str(reqs)]
    rc = main(["rare", str(spec), *args, "--out", str(tmp_path / "s")])
    cap = capsys.readouterr()
    text = cap.out
    assert rc == 1, cap.err
    assert "budget exhausted: the next batch would exceed --max-runs 500 (500 calls flown)" in text
    assert "the first 200 calls are iid: p_f <= 1.487e-02 at 95 %" in text
    assert (tmp_path / "s" / "report" / "index.html").is_file()


def test_flat_limit_state_is_named():
    """A pass/fail flag (g = +-1) gives subset nothing to follow: said so, no estimate."""
    sp = rv.spec()
    r = LimitStateRunner.for_spec(sp, "flag", beta_for("linear", 1e-4, 10))
    res = estimate(sp, rv.margins_fn(), RareSettings("subset", 1000, seed=1, per_level=200), LimitStateBatches(r))
    assert res.status in ("budget_exhausted", "no_failure") and "a flat limit state" in res.message


def test_quick_validation_known_limit_state():
    """Reduced validation (the full table: benchmarks/rare_validation.py, test_full_validation): CE-IS on the
    linear 1e-4 limit state over 20 seeds: empirical CV within 1.5x of the reported one, 95 % interval
    covering the truth in >= 85 % of seeds, CV <= 0.3 within 5000 calls."""
    rows = rv.table([rv.CASES[1]], 20, "vector", ("ce-is",))
    (row,) = rows
    assert 1 / 1.5 <= row["ratio"] <= 1.5, row
    assert row["coverage"] >= 0.85, row
    assert row["cv_emp"] <= 0.3 and row["calls"] <= 5000 and row["no_estimate"] == 0, row


@pytest.mark.slow
def test_full_validation():
    """The issue's criteria on every smooth single-region limit state, for the method that reaches them
    (docs/STATISTICS.md has the whole table, including the cases where methods fail)."""
    want = {
        ("linear", 1e-4): ("ce-is", "nais"),
        ("linear", 1e-6): ("ce-is", "nais"),
        ("parabolic c=+0.1", 1e-4): ("nais",),
        ("parabolic c=+0.1", 1e-6): ("nais",),
        ("parabolic c=+0.3", 1e-6): ("nais",),
        ("parabolic c=-0.1", 1e-4): ("nais",),
    }
    cases = [c for c in rv.CASES if (c[0], c[2]) in want]
    rows = rv.table(cases, 20, "vector", ("ce-is", "nais"))
    for r in rows:
        if r["method"] not in want[(r["case"], round(r["p_true"], 12))]:
            continue
        assert 1 / 1.5 <= r["ratio"] <= 1.5, r
        assert r["coverage"] >= 0.85, r
        tgt = 0.5 if r["p_true"] < 1e-5 else 0.3
        assert r["cv_emp"] <= tgt and r["no_estimate"] == 0, r
