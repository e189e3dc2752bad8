"""The limit state g (mc.analysis.limit_state): the smallest margin, g <= 0 exactly for the runs failing any
criterion; the continuous margins of the pass/fail tests ([[check.margin]] terms, a scale for a limit of 0)
equal their arithmetic on planted values."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.analysis.check import check, margin_frame
from mc.analysis.dataset_reader import open_campaign
from mc.analysis.limit_state import NO_MARGIN, limit_state
from mc.analysis.requirements import TINY, for_campaign, load_requirements, requirements_from_dict
from mc.errors import InputError

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"


def _reqs():
    return requirements_from_dict(
        {
            "parameters": {"T_ref": 0.3, "F": 10.0},
            "check": [
                {
                    "name": "no_slack",
                    "column": "slack",
                    "op": "==",
                    "value": 0,
                    "reason": "r",
                    "margin": [{"column": "T_min", "op": ">", "value": 0.0, "scale": "T_ref"}],
                },
                {"name": "push", "column": "push", "op": "<=", "value": 0.0, "scale": "F", "reason": "r"},
                {"name": "alpha", "column": "a", "op": "<", "value": 30.0, "reason": "r"},
            ],
        }
    )


def _df():
    return pd.DataFrame(
        {
            "run_id": np.arange(7),
            "status": [0, 0, 0, 0, 0, 0, 3],
            "slack": [0, 0, 2, 0, 0, 0, 0],
            "T_min": [0.15, 0.0, 0.0, 0.3, 0.3, 0.3, np.nan],
            "push": [0.0, 0.0, 0.0, 5.0, 0.0, 0.0, np.nan],
            "a": [10.0, 10.0, 10.0, 10.0, 30.0, 27.0, np.nan],
        }
    )


def test_term_and_scale_margins_on_planted_values():
    reqs, df = _reqs(), _df()
    ns, push, alpha = reqs.criteria
    # a passing run keeps its tension over T_ref (0 on the limit: 0 N without a counted slack); a failing run
    # whose measure does not see the failure is -1; status 3 has no margin
    np.testing.assert_allclose(ns.margin(df)[:6], [0.5, TINY, -1.0, 1.0, 1.0, 1.0], rtol=1e-12)
    assert np.isnan(ns.margin(df)[6])
    # a limit of 0 with a scale: passing runs sit on it (+1), a push beyond it is graded by the scale
    np.testing.assert_allclose(push.margin(df)[:6], [1.0, 1.0, 1.0, -0.5, 1.0, 1.0], rtol=1e-12)
    assert push.graded and ns.graded


def test_g_is_the_smallest_margin_and_its_sign_is_the_verdict():
    reqs, df = _reqs(), _df()
    ls = limit_state(df, reqs)
    want_fail = [False, False, True, True, True, False, True]  # run 4: 30 < 30 fails on the limit
    assert ls.failed.tolist() == want_fail
    assert ((ls.g <= 0) == ls.failed).all() and ((ls.g < 0) == ls.failed).all() and ls.n_disagree == 0
    assert ls.g[0] == pytest.approx(0.5) and ls.governing[0] == "no_slack"
    assert ls.g[1] == TINY  # on the limit: passes, never exactly 0
    assert ls.g[3] == pytest.approx(-0.5) and ls.governing[3] == "push"
    assert ls.g[4] < 0  # the strict test fails on its limit: just beyond it
    assert ls.g[6] == NO_MARGIN  # no value: counts -1
    assert ls.g[5] == pytest.approx(0.1)  # (30 - 27) / 30
    assert set(ls.frame().columns) >= {"run_id", "g", "governing", "failed", "no_slack", "push", "alpha"}


def test_margin_terms_are_validated():
    base = {"name": "c", "column": "x", "op": "==", "value": 0, "reason": "r"}
    bad = [
        ({"margin": [{"column": "y", "op": "==", "value": 0}]}, "graded test"),
        ({"margin": [{"column": "y", "op": ">", "value": 0, "reason": "no"}]}, "reason"),
        ({"margin": [{"column": "y", "op": ">", "value": 0, "scale": "nope"}]}, "nope"),
        ({"margin": "tension"}, "margin"),
    ]
    for extra, word in bad:
        with pytest.raises(InputError, match=word):
            requirements_from_dict({"check": [{**base, **extra}]})
    with pytest.raises(InputError, match="scale: only used with a one-sided op"):
        requirements_from_dict({"check": [{**base, "op": "within_abs", "tol": 1.0, "scale": 2.0}]})


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    base = tmp_path_factory.mktemp("ls")
    return make_fake_campaign(
        base / "runs" / "g", 120, n_t=21, chunk_size=60, violate={"failed": [3], "spin": [5], "alpha": [11]}
    )


def test_shipped_requirements_every_criterion_graded_and_g_matches_check(camp):
    reqs = load_requirements(REQ)
    assert all(c.graded for c in reqs.criteria)  # no pass/fail-only criterion left
    res = check(camp["path"], REQ, print_table=False)
    with pytest.raises(InputError, match="resolve them"):  # case.L_d_m / nominal.omega_final unresolved
        limit_state(open_campaign(camp["path"]).summary, reqs)
    reqs = for_campaign(reqs, open_campaign(camp["path"]))
    ls = limit_state(open_campaign(camp["path"]).summary, reqs)
    assert int((ls.g <= 0).sum()) == res.overall.k and ls.n_disagree == 0
    assert sorted(int(r) for r in ls.run_id[ls.g <= 0]) == sorted(res.overall.failed_run_ids)
    # what mc rare reads (check.margin_frame): never 0, its minimum is the same g
    mf = margin_frame(open_campaign(camp["path"]).summary, reqs)
    M = mf[[c.name for c in reqs.criteria]].to_numpy(float)
    assert (M[np.isfinite(M)] != 0).all()
    d = res.to_dict()["limit_state"]
    assert d["event"] == "g <= 0" and d["n_failing"] == res.overall.k and len(d["g"]) == res.n
    assert "limit state g = smallest margin" in res.table()


def test_new_outputs_on_a_real_run():
    """tension_min_N (observer, t > 0) is a minimum over a superset of tension_min_after_deploy_N's times, and
    budget_used_frac is the larger of the two budget fractions."""
    import mc

    case = mc.load_case("deployable")
    s = mc.run_case(case, history=False).summary
    assert 0.0 <= s.tension_min_N <= s.tension_min_after_deploy_N
    assert s.budget_used_frac == max(s.rhs_evals / case.max_rhs_evals, s.events / case.max_events)
    assert 0.0 < s.budget_used_frac < 1.0


def test_shipped_no_slack_margin_is_the_tension_after_deployment():
    """docs/MODEL.md D23: no_slack (no slack event after t_settle) is graded by the least tension after deployment,
    tension_min_after_deploy_N / tension_ref_N, not by the least tension since separation: a run that touches 0 N
    at the separation bounce without a slack event keeps the full margin; a run with slack after deployment
    gets -1 whatever its sampled tension (D18's one-cycle events can leave it above 0)."""
    reqs = load_requirements(REQ)
    no_slack = reqs.criterion("no_slack")
    ref = reqs.parameters["tension_ref_N"]
    df = pd.DataFrame(
        {
            "run_id": [0, 1, 2],
            "status": [0, 0, 0],
            "slack_events_after_deploy": [0, 0, 7],
            "tension_min_N": [0.0, 0.12, 0.0],  # since separation: 0 N at the bounce in run 0
            "tension_min_after_deploy_N": [0.27, 0.12, 3.2e-8],
        }
    )
    m = no_slack.margin(df)
    np.testing.assert_allclose(m[:2], [0.27 / ref, 0.12 / ref], rtol=1e-15)
    assert m[2] == -1.0 and ref == pytest.approx(0.3)
