"""Margins (requirements.MARGIN_NORMALISATION) equal the requirement arithmetic on planted values;
`mc check --json` and mc.check(...) carry them; non-criterion exposures are counted generically."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.analysis.check import check, evaluate, exposures
from mc.analysis.dataset_reader import open_campaign
from mc.analysis.requirements import TINY, for_campaign, load_requirements, requirements_from_dict
from mc.cli import main as cli_main
from mc.errors import InputError

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"


def _req(**chk):
    base = dict(name="c", reason="r")
    return requirements_from_dict({"parameters": {"w": 0.015}, "check": [{**base, **chk}]}).criteria[0]


def test_margin_arithmetic_on_planted_values():
    df = pd.DataFrame(
        {
            "run_id": [0, 1, 2, 3, 4],
            "status": [0, 0, 0, 0, 3],
            "x": [0.015, 0.0165, 0.0123, 0.0185, np.nan],
            "a": [0.0, 15.0, 30.0, 33.0, 1.0],
            "d": [0.2, 0.5, 0.1, 1.0, 1.0],
            "s1": [500.0, 503.0, 500.0, 500.0, 500.0],
            "s2": [500.0, 499.0, 510.0, 500.0, 500.0],
        }
    )
    spin = _req(column="x", op="within_rel", value="w", tol=0.2)
    band = 0.2 * 0.015
    assert spin.band == pytest.approx(band)
    want = [1.0, (band - 0.0015) / band, (band - 0.0027) / band, (band - 0.0035) / band]
    np.testing.assert_allclose(spin.margin(df)[:4], want, rtol=1e-12)
    assert math.isnan(spin.margin(df)[4])  # status 3: no margin
    assert spin.margin(df)[2] == pytest.approx(0.1)  # 10 % of the band left
    assert spin.margin(df)[3] < 0 and not spin.passes(df)[3]  # outside: negative, fails
    alpha = _req(column="a", op="<=", value=30.0)
    np.testing.assert_allclose(alpha.margin(df)[:4], [1.0, 0.5, TINY, -0.1], rtol=1e-12)  # on the limit: +TINY
    dist = _req(column="d", op=">=", value=0.2)
    np.testing.assert_allclose(dist.margin(df)[:4], [TINY, 1.5, -0.5, 4.0], rtol=1e-12)
    sides = _req(columns=["s1", "s2"], op="within_rel", value=500.0, tol=0.01)  # band 5 m, worst column
    m, v = sides.governing(df)
    np.testing.assert_allclose(m[:4], [1.0, 1 - 3 / 5, 1 - 10 / 5, 1.0], rtol=1e-12)
    np.testing.assert_allclose(v[:3], [500.0, 503.0, 510.0])
    flag = _req(column="status", op="==", value=0)
    np.testing.assert_allclose(flag.margin(df)[:4], [1, 1, 1, 1])
    absr = _req(column="a", op="within_abs", value=10.0, tol=20.0)
    np.testing.assert_allclose(absr.margin(df)[:4], [0.5, 0.75, TINY, -0.15], rtol=1e-12)
    # a margin is never 0: its sign is the verdict on every run with a value
    for c in (spin, alpha, dist, sides, absr):
        mm = c.margin(df)
        fin = np.isfinite(mm)
        assert (mm[fin] != 0).all() and np.array_equal(mm[fin] > 0, c.passes(df)[fin])


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    base = tmp_path_factory.mktemp("marg")
    return make_fake_campaign(
        base / "runs" / "m", 120, n_t=21, chunk_size=60, violate={"failed": [3], "spin": [5], "alpha": [11]}
    )


def test_check_margins_table_json_and_python(camp, capsys):
    res = check(camp["path"], REQ, print_table=False)
    df = open_campaign(camp["path"]).summary
    reqs = for_campaign(load_requirements(REQ), open_campaign(camp["path"]))  # nominal.omega_final of the campaign
    spin = reqs.criterion("final_spin")
    om = df["omega_final"].to_numpy(float)
    lim = spin.value
    want = (spin.tol * lim - np.abs(om - lim)) / (spin.tol * lim)
    ok = df["status"].to_numpy() == 0
    np.testing.assert_allclose(res.margins["final_spin"].to_numpy()[ok], want[ok], rtol=1e-12)
    row = {r.name: r for r in res.margin_table}["final_spin"]
    assert row.worst_run == 5 and row.worst_value == pytest.approx(om[5]) and row.k >= 1
    assert row.worst_margin == pytest.approx(want[ok].min())
    assert row.p_lo == pytest.approx(np.percentile(om[ok], 0.1))
    a = {r.name: r for r in res.margin_table}["alpha_bounded"]
    assert a.worst_run == 11 and a.worst_margin == pytest.approx((30 - 45) / 30)
    # the run that did not complete (3) is furthest beyond a limit: completed's margin -1 (its budget term)
    assert (res.binding.name, res.binding.worst_run, res.binding.worst_margin) == ("completed", 3, -1.0)
    m, which = res.min_margin
    assert which[list(df["run_id"]).index(11)] == "alpha_bounded" and m[list(df["run_id"]).index(3)] == -1.0
    # the CLI's JSON carries the same numbers
    rc = cli_main(["check", str(camp["path"]), "--requirements", str(REQ), "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 1 and "band" in d["margin_normalisation"]
    i5 = d["margins"]["run_id"].index(5)
    assert d["margins"]["final_spin"][i5] == pytest.approx(res.margins["final_spin"].iloc[i5])
    assert d["margins"]["final_spin"][d["margins"]["run_id"].index(3)] is None
    assert d["binding"]["name"] == "completed"
    assert {r["name"] for r in d["margin_summary"]} == {c.name for c in reqs.criteria}


def test_exposures_generic(camp):
    c = open_campaign(camp["path"])
    reqs = load_requirements(REQ)
    ex = {e.name: e for e in exposures(c, reqs)}
    sub = c.summary[c.ok]
    a = ex.get("alpha_bounded:alpha_max_all_deg")
    want = int((sub["alpha_max_all_deg"] > 30).sum())
    assert (a.count if a else 0) == want
    # a rating in [parameters] that no criterion bounds is an exposure; made a criterion, it is not
    p = sub[[f"reel_power_max_{k}_W" for k in (1, 2, 3)]].to_numpy().max(axis=1)
    only_param = requirements_from_dict(
        {
            "parameters": {"reel_power_limit_W": 10.0},
            "check": [{"name": "alpha", "column": "alpha_max_deg", "op": "<=", "value": 30.0, "reason": "r"}],
        }
    )
    ex1 = {e.name: e for e in exposures(c, only_param)}
    assert ex1["reel_power_limit_W"].count == int((p > 10.0).sum()) > 0
    assert "reel_power_limit_W" not in ex  # pipelines/requirements.toml bounds it by a [[check]]
    data = {
        "parameters": {"reel_power_limit_W": 20.0},
        "check": [
            {
                "name": "power",
                "columns": [f"reel_power_max_{k}_W" for k in (1, 2, 3)],
                "reduce": "max",
                "op": "<=",
                "value": "reel_power_limit_W",
                "unit": "W",
                "reason": "rating",
            },
            {"name": "alpha", "column": "alpha_max_deg", "op": "<=", "value": 30.0, "reason": "r"},
        ],
    }
    r2 = requirements_from_dict(data)
    names = {e.name for e in exposures(c, r2)}
    assert "reel_power_limit_W" not in names
    res = evaluate(c, r2)
    assert {r.name for r in res.margin_table} == {"power", "alpha"}


def test_a_limit_without_scale_names_the_run_furthest_beyond_it():
    """reel_push <= 0 N has no band (margin +-1): its margin row's worst run is the one that pushes hardest,
    not the first that pushes at all (the paper's reading: 427 N, not 0.001 N)."""
    from mc.analysis.check import _result, margin_frame, margin_rows

    df = pd.DataFrame(
        {
            "run_id": np.arange(6),
            "status": [0] * 6,
            "reel_push_max_1_N": [0.0, 0.0, 0.001, 0.0, 300.0, 0.0],
            "reel_push_max_2_N": [0.0, 0.0, 0.0, 0.0, 0.0, 427.0],
            "reel_push_max_3_N": [0.0] * 6,
        }
    )
    reqs = requirements_from_dict(
        {
            "check": [
                {
                    "name": "reel_push",
                    "columns": [f"reel_push_max_{k}_N" for k in (1, 2, 3)],
                    "reduce": "max",
                    "op": "<=",
                    "value": 0.0,
                    "unit": "N",
                    "reason": "brake only",
                }
            ]
        }
    )
    c = reqs.criteria[0]
    fail = ~c.passes(df)
    assert df["run_id"][fail].tolist() == [2, 4, 5]
    res = _result(c.name, c.label, c.reason, fail, df["run_id"].to_numpy(), 0.95, 0.01)
    row = margin_rows(margin_frame(df, reqs), df, reqs, [res])[0]
    assert not row.graded
    assert (row.worst_run, row.worst_value) == (5, 427.0)


def test_a_margin_term_the_campaign_predates_is_left_out_and_the_verdict_kept(caplog):
    """A campaign flown before an output existed (the 5000-run campaigns of issue 31 lack budget_used_frac):
    the term that reads it is left out with a one-line warning, the other term still grades, and with no term
    left the test is graded by its own verdict (+1 / -1).  A column no code ever wrote is still an error."""
    from mc.analysis.criteria import _warn_predates

    _warn_predates.cache_clear()  # said once per process: another test may have said it already
    df = pd.DataFrame({"run_id": [0, 1, 2], "status": [0, 0, 2], "tension_min_after_deploy_N": [0.15, 0.3, 0.0]})
    terms = [
        {"column": "budget_used_frac", "op": "<", "value": 1.0, "scale": 1.0},
        {"column": "tension_min_after_deploy_N", "op": ">", "value": 0.0, "scale": 0.3},
    ]
    both = _req(column="status", op="==", value=0, margin=terms)
    assert both.graded_on(df)
    np.testing.assert_allclose(both.margin(df)[:2], [0.5, 1.0], rtol=1e-12)
    assert both.margin(df)[2] == -1.0 and both.governing_term(df)[0] == 1  # indexes the criterion's terms
    assert "budget_used_frac" in caplog.text and "verdict is unchanged" in caplog.text
    only = _req(column="status", op="==", value=0, margin=terms[:1])
    assert not only.graded_on(df)
    np.testing.assert_array_equal(only.margin(df), [1.0, 1.0, -1.0])
    bad = _req(column="status", op="==", value=0, margin=[{**terms[0], "column": "nope"}])
    with pytest.raises(InputError, match="margin column 'nope' not in the campaign summary"):
        bad.margin(df)
