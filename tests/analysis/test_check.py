"""Requirements parsing, verdict statistics (Clopper-Pearson, runs needed, order-statistic
tolerance bounds) and `mc check` on synthetic campaigns with known k and n."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tests.helpers.fake_campaign import CHECK_NAMES, expected_failures, make_fake_campaign, restamp
from mc.errors import McError
from mc.analysis.check import check, evaluate
from mc.cli import main as report_main
from mc.analysis.dataset_reader import open_campaign
from mc.analysis.requirements import load_requirements, requirements_from_dict
from mc.analysis.stats import cp_lower, cp_upper, order_stat_index, runs_needed, runs_needed_tolerance, tolerance_bound

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"


# --- statistics --------------------------------------------------------------------------------
@pytest.mark.parametrize("n", [1, 2, 10, 57, 300, 5000])
@pytest.mark.parametrize("conf", [0.9, 0.95, 0.99])
def test_cp_upper_matches_scipy_binomtest(n, conf):
    for k in sorted({k for k in (0, 1, 2, n // 3, n - 1, n) if 0 <= k <= n}):
        ref = stats.binomtest(k, n, alternative="less").proportion_ci(confidence_level=conf, method="exact").high
        assert cp_upper(k, n, conf) == pytest.approx(ref, rel=1e-9, abs=1e-12)
        lo = stats.binomtest(k, n, alternative="greater").proportion_ci(confidence_level=conf, method="exact").low
        assert cp_lower(k, n, conf) == pytest.approx(lo, rel=1e-9, abs=1e-12)


def test_cp_upper_k0_closed_form():
    for n in (1, 10, 299, 1000):
        assert cp_upper(0, n, 0.95) == pytest.approx(1 - 0.05 ** (1 / n), rel=1e-10)
    assert cp_upper(0, 0, 0.95) == 1.0


@pytest.mark.parametrize(
    "rate,conf,expect", [(0.01, 0.95, 299), (0.05, 0.95, 59), (0.001, 0.95, 2995), (0.01, 0.99, 459), (0.1, 0.9, 22)]
)
def test_runs_needed(rate, conf, expect):
    n = runs_needed(rate, conf)
    assert n == expect
    assert 1 - (1 - rate) ** n >= conf > 1 - (1 - rate) ** (n - 1)
    # consistent with the Clopper-Pearson bound at k = 0: n runs suffice, n - 1 do not
    assert cp_upper(0, n, conf) <= rate < cp_upper(0, n - 1, conf)


def test_order_statistic_known_table():
    # classic distribution-free one-sided tolerance limits, 99 % coverage, 95 % confidence:
    # the minimum needs n >= 299, the 2nd smallest n >= 473, the 3rd n >= 628
    assert runs_needed_tolerance(0.99, 0.95) == 299
    assert order_stat_index(298, 0.99, 0.95) is None
    assert order_stat_index(299, 0.99, 0.95) == 1
    assert order_stat_index(472, 0.99, 0.95) == 1
    assert order_stat_index(473, 0.99, 0.95) == 2
    assert order_stat_index(627, 0.99, 0.95) == 2
    assert order_stat_index(628, 0.99, 0.95) == 3
    # 90 % / 90 %: minimum from n = 22 (0.9^22 = 0.098)
    assert order_stat_index(21, 0.9, 0.9) is None and order_stat_index(22, 0.9, 0.9) == 1


def test_order_statistic_bound_brute_force():
    """The chosen order statistic lies below the (1 - coverage) quantile with the promised
    probability: Monte Carlo over many samples of a known distribution."""
    rng = np.random.default_rng(42)
    n, cov, conf = 80, 0.9, 0.9
    r = order_stat_index(n, cov, conf)
    exact = stats.binom.sf(r - 1, n, 1 - cov)  # P(X_(r) <= q)
    assert exact >= conf and stats.binom.sf(r, n, 1 - cov) < conf  # r is the largest admissible
    M = 20000
    x = rng.exponential(size=(M, n))
    q = -math.log(cov)  # (1 - cov) quantile of Exp(1): P(X <= q) = 1 - cov
    lower = np.array([tolerance_bound(row, cov, conf, "lower")[0] for row in x[:2000]])
    xs = np.sort(x, axis=1)
    hit = (xs[:, r - 1] <= q).mean()
    assert abs(hit - exact) < 4 * math.sqrt(exact * (1 - exact) / M)
    assert np.all(lower == xs[:2000, r - 1])
    # upper side by symmetry: X_(n+1-r) >= the cov quantile
    qu = -math.log(1 - cov)
    upper = xs[:, n - r]
    hit_u = (upper >= qu).mean()
    assert abs(hit_u - exact) < 4 * math.sqrt(exact * (1 - exact) / M)
    b, rr, nn = tolerance_bound(x[0], cov, conf, "upper")
    assert b == xs[0, n - r] and rr == r and nn == n


def test_tolerance_bound_failures_count_as_worst():
    x = np.linspace(1.0, 2.0, 300)
    b, r, n = tolerance_bound(x, 0.99, 0.95, "lower")
    assert (b, r, n) == (1.0, 1, 300)
    x[5] = np.nan
    assert tolerance_bound(x, 0.99, 0.95, "lower")[0] == -np.inf
    assert tolerance_bound(x, 0.99, 0.95, "upper")[0] == np.inf
    assert tolerance_bound(x[:100], 0.99, 0.95)[0] is None


# --- requirements TOML -------------------------------------------------------------------------
def test_requirements_file_parses():
    raw = load_requirements(REQ)
    assert raw.refs == ("case.L_d_m", "nominal.omega_final")  # the shipped file follows the campaign's case
    reqs = raw.resolve({"case": {"L_d_m": 500.0}, "nominal": {"omega_final": 0.01493}})
    names = [c.name for c in reqs.criteria]
    assert names == CHECK_NAMES
    assert (
        reqs.parameters["L_d_m"] == 500.0 and reqs.parameters["omega_nominal"] == 0.01493
    )  # mc nominal --case nominal
    c = reqs.criterion("tether_length")
    assert c.op == "within_rel" and c.tol == 0.01 and c.value == 500.0 and c.value_ref == "L_d_m"
    assert c.thresholds() == [495.0, 505.0]
    assert reqs.criterion("final_spin").thresholds() == pytest.approx([0.01493 * 0.8, 0.01493 * 1.2])
    assert all(c.reason for c in reqs.criteria)
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.op = "<"  # frozen


def _base_check(**kw):
    d = dict(name="c1", column="dist_min_m", op=">=", value=0.2, reason="r")
    d.update(kw)
    return {k: v for k, v in d.items() if v is not None}


@pytest.mark.parametrize(
    "bad,key",
    [
        (dict(op="=<"), "check.c1: op"),
        (dict(reason=None), "check.c1: reason"),
        (dict(value="nope"), "check.c1: value"),
        (dict(value=None), "check.c1: value"),
        (dict(op="within_rel"), "check.c1: tol"),
        (dict(tol=0.1), "check.c1: tol"),
        (dict(colour="red"), "check.c1: colour"),
        (dict(name="a b"), "name"),
        (dict(reduce="mean", columns=["a", "b"], column=None), "check.c1: reduce"),
        (dict(columns=["a"]), "check.c1: column"),
        (dict(value=True), "check.c1: value"),
    ],
)
def test_requirements_errors_name_file_and_key(bad, key):
    data = {"check": [_base_check(**bad)]}
    with pytest.raises(McError) as ei:
        requirements_from_dict(data, "req.toml")
    msg = str(ei.value)
    assert msg.startswith("req.toml: ") and key in msg and "\n" not in msg


def test_requirements_file_errors(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text("[[check]\nname=")
    with pytest.raises(McError, match=r"r\.toml: invalid TOML"):
        load_requirements(p)
    with pytest.raises(McError, match="not found"):
        load_requirements(tmp_path / "missing.toml")
    p.write_text(
        '[[check]]\nname="a"\ncolumn="x"\nop="<="\nvalue=1\nreason="r"\n'
        '[[check]]\nname="a"\ncolumn="y"\nop="<="\nvalue=1\nreason="r"\n'
    )
    with pytest.raises(McError, match="duplicate"):
        load_requirements(p)
    p.write_text('[parameters]\nx="a"\n[[check]]\nname="a"\ncolumn="x"\nop="<="\nvalue=1\nreason="r"\n')
    with pytest.raises(McError, match=r"parameters\.x"):
        load_requirements(p)
    p.write_text(
        '[[check]]\nname="a"\ncolumn="x"\nop="<="\nvalue=1\nreason="r"\n[[tolerance]]\ncolumn="x"\ncoverage=1.5\n'
    )
    with pytest.raises(McError, match=r"tolerance\[0\]: coverage"):
        load_requirements(p)


# --- verdict on hand-made datasets -------------------------------------------------------------
VIOL = {
    "failed": [3, 17],
    "spin": [5, 17],
    "slack": [8, 9],
    "spread": [10],
    "alpha": [11],
    "collision": [12, 40],
    "not_formed": [13],
    "short_tether": [14],
    "alpha_prev": [15],
}


@pytest.fixture(scope="module")
def bad_campaign(tmp_path_factory):
    return make_fake_campaign(
        tmp_path_factory.mktemp("bad") / "runs" / "bad", 250, violate=VIOL, histories=False, chunk_size=60
    )


def test_known_k_and_n(bad_campaign, capsys):
    info = bad_campaign
    res = check(info["path"], REQ, 0.01, 0.95)
    exp = expected_failures(info)
    got = {c.name: c.k for c in res.criteria}
    got["overall"] = res.overall.k
    assert got == exp
    assert exp["overall"] == 12 and exp["completed"] == 2 and exp["tether_length"] == 4
    for c in res.criteria + [res.overall]:
        assert c.n == 250
        assert c.rate == pytest.approx(c.k / 250)
        ref = stats.binomtest(c.k, 250, alternative="less").proportion_ci(0.95, method="exact").high
        assert c.upper == pytest.approx(ref, rel=1e-9)
        assert (c.runs_needed == 299) if c.k == 0 else c.runs_needed is None
    # failed integrations fail every criterion, never dropped
    for c in res.criteria:
        assert {3, 17} <= set(c.failed_run_ids)
    assert res.exit_code == 1 and not res.passed
    out = capsys.readouterr().out
    assert "overall" in out and "verdict: FAIL" in out and "no_slack" in out
    # the verdict line counts the failing requirements (k > 0) and names the three most failed, as the
    # report's first screen does; --json carries the same
    failing = sorted((c for c in CHECK_NAMES if exp[c]), key=lambda c: -exp[c])
    top = ", ".join(f"{c} ({exp[c]} runs)" for c in failing[:3])
    line = out.strip().splitlines()[-1]
    assert line == res.verdict_line() and line.endswith(f"; {len(failing)} failing requirements: {top} and 9 more")
    d = json.loads(res.to_json())
    assert d["n_failing_requirements"] == len(failing) == 12 and d["verdict_line"] == line
    assert [(f["name"], f["k"]) for f in d["failing_requirements"]] == [(c, exp[c]) for c in failing]


def test_pass_and_zero_failure_small_n(tmp_path):
    big = make_fake_campaign(tmp_path / "big", 400, histories=False, chunk_size=150)
    res = check(big["path"], REQ, 0.01, 0.95, print_table=False)
    assert res.verdict_line().endswith("(upper bound < allowed); 0 failing requirements")
    assert res.to_dict()["failing_requirements"] == [] and res.to_dict()["n_failing_requirements"] == 0
    assert res.overall.k == 0 and res.overall.runs_needed == 299
    assert res.overall.upper == pytest.approx(1 - 0.05 ** (1 / 400))
    assert res.exit_code == 0
    # 99 % / 95 % order-statistic bound on the spin: n=400 >= 299 -> the minimum
    tol = [t for t in res.tolerances if t.column == "omega_final"][0]
    assert tol.order == 1 and tol.bound == pytest.approx(big["summary"]["omega_final"].min())
    small = make_fake_campaign(tmp_path / "small", 200, histories=False)
    res = check(small["path"], REQ, 0.01, 0.95, print_table=False)
    assert res.overall.k == 0 and res.exit_code == 1  # 200 < 299 runs: cannot claim 1 %
    assert res.verdict == "INCONCLUSIVE" and "99 further clean runs would PASS" in res.table()
    assert check(small["path"], REQ, 0.02, 0.95, print_table=False).exit_code == 0


def test_nan_output_with_status_ok_fails(tmp_path):
    info = make_fake_campaign(tmp_path / "c", 50, histories=False)
    import pyarrow.parquet as pq

    f = sorted((tmp_path / "c" / "summary").glob("*.parquet"))[0]
    df = pq.read_table(f).to_pandas()
    df.loc[0, "dist_min_m"] = float("nan")
    df.to_parquet(f, index=False)
    restamp(info["path"])  # the edit is on purpose: record its checksum
    res = evaluate(open_campaign(info["path"]), load_requirements(REQ))
    assert {c.name: c.k for c in res.criteria}["no_collision"] == 1
    assert res.overall.k == 1


def test_cli_exit_codes(bad_campaign, tmp_path, capsys):
    d = str(bad_campaign["path"])
    assert report_main(["check", d, "--requirements", str(REQ)]) == 1
    capsys.readouterr()
    assert report_main(["check", d, "--max-failure-rate", "0.3", "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    assert js["overall"]["k"] == 12 and js["passed"] is True and js["exit_code"] == 0
    assert report_main(["check", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not found" in err
    bad = tmp_path / "bad.toml"
    bad.write_text('[[check]]\nname="x"\ncolumn="dist_min_m"\nop="~"\nvalue=1\nreason="r"\n')
    assert report_main(["check", d, "--requirements", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: check.x: op" in err and err.count("\n") == 1
    unknown = tmp_path / "unknown.toml"
    unknown.write_text('[[check]]\nname="x"\ncolumn="no_such_output"\nop="<="\nvalue=1\nreason="r"\n')
    assert report_main(["check", d, "--requirements", str(unknown)]) == 2
    assert "no_such_output" in capsys.readouterr().err
    empty = tmp_path / "empty_campaign"
    empty.mkdir()
    assert report_main(["check", str(empty)]) == 2


@pytest.mark.parametrize("n, k, verdict, code", [(40, 0, "INCONCLUSIVE", 1), (300, 0, "PASS", 0), (40, 5, "FAIL", 1)])
def test_three_state_verdict_cli(tmp_path, capsys, n, k, verdict, code):
    """Acceptance: at 1 % and 95 %, 0/40 is INCONCLUSIVE (exit 1), 0/300 PASS (exit 0), 5/40 FAIL (exit 1);
    printed, in the JSON, with the further clean runs that would decide it."""
    info = make_fake_campaign(tmp_path / "c", n, histories=False, violate={"failed": list(range(k))})
    d = str(info["path"])
    assert (
        report_main(["check", d, "--requirements", str(REQ), "--max-failure-rate", "0.01", "--confidence", "0.95"])
        == code
    )
    out = capsys.readouterr().out
    assert f"verdict: {verdict}" in out and "above ?" not in out and "below ?" not in out
    # the confidence comes from the requirements' [acceptance] (0.90) unless given
    args = ["check", d, "--requirements", str(REQ), "--max-failure-rate", "0.01", "--confidence", "0.95", "--json"]
    assert report_main(args) == code
    js = json.loads(capsys.readouterr().out)
    assert js["verdict"] == verdict and js["exit_code"] == code and js["overall"]["k"] == k
    if verdict == "INCONCLUSIVE":
        assert js["runs_to_pass"] == 259  # 0/299 is the first PASS at 1 %, 95 %
        assert "259 further clean runs would PASS" in out
    else:
        assert js["runs_to_pass"] == (0 if verdict == "PASS" else js["runs_to_pass"])


def test_verdict_states_and_runs_to_decide():
    from mc.analysis.stats import clean_runs_to_pass, failures_to_fail, verdict

    assert verdict(0, 298, 0.01) == "INCONCLUSIVE" and verdict(0, 299, 0.01) == "PASS"
    assert clean_runs_to_pass(0, 40, 0.01) == 259 and clean_runs_to_pass(0, 298, 0.01) == 1
    for k, n in [(0, 40), (1, 40), (3, 500), (0, 0)]:
        m = clean_runs_to_pass(k, n, 0.01)
        assert verdict(k, n + m, 0.01) == "PASS" and (m == 0 or verdict(k, n + m - 1, 0.01) != "PASS")
        j = failures_to_fail(k, n, 0.01)
        assert verdict(k + j, n + j, 0.01) == "FAIL" and (j == 0 or verdict(k + j - 1, n + j - 1, 0.01) != "FAIL")
    # FAIL exactly when the lower bound exceeds the allowed rate
    assert verdict(5, 40, 0.01) == "FAIL" and cp_lower(5, 40) > 0.01
