"""Requirements in the field's form (issue 31, part 1): success / confidence beside the allowed failure rate,
the run planner and the warning when n cannot reach PASS.  Published run counts: Hanson & Beard,
NASA/TP-2010-216447 (2010), as tabulated in ../shared/design/reliability-anchors.md."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.helpers.fake_campaign import make_fake_campaign
from mc.analysis.check import check, verdict_level
from mc.analysis.requirements import load_requirements, requirements_from_dict
from mc.analysis.stats import (
    acceptance_level,
    cannot_pass_warning,
    cp_upper,
    failures_allowed,
    plan_table,
    runs_for_failures,
    runs_needed,
)
from mc.cli import main as cli_main
from mc.errors import InputError

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"
P3S = 1.0 - 0.9973


def test_published_run_counts():
    assert plan_table(P3S, 0.90) == [(0, 852), (1, 1440), (2, 1970), (3, 2473)]
    assert failures_allowed(5000, P3S, 0.90) == 8 and failures_allowed(10_000, P3S, 0.90) == 19
    assert runs_for_failures(0, P3S, 0.95) == 1109
    assert runs_for_failures(0, 1 - 0.99865, 0.90) == 1705
    assert runs_for_failures(0, 1 - 0.999, 0.90) == 2302
    assert runs_for_failures(0, 0.01, 0.95) == 299 == runs_needed(0.01, 0.95)
    assert failures_allowed(851, P3S, 0.90) == -1


@pytest.mark.parametrize("rate,conf", [(0.0027, 0.9), (0.01, 0.95), (0.05, 0.5), (1e-4, 0.99)])
def test_runs_for_failures_is_the_first_n_that_passes(rate, conf):
    for k in range(4):
        n = runs_for_failures(k, rate, conf)
        assert cp_upper(k, n, conf) < rate <= cp_upper(k, n - 1, conf)
        assert failures_allowed(n, rate, conf) >= k > failures_allowed(n - 1, rate, conf) - (k == 0)


def test_one_form_derived_from_the_other_and_disagreement_is_an_error():
    assert acceptance_level(success=0.9973, confidence=0.9) == pytest.approx((P3S, 0.9), rel=1e-12)
    assert acceptance_level(max_failure_rate=0.01, confidence=0.95) == (0.01, 0.95)
    assert acceptance_level(success=0.99, max_failure_rate=0.01, confidence=0.95)[0] == pytest.approx(0.01)
    with pytest.raises(InputError, match="disagree"):
        acceptance_level(success=0.99, max_failure_rate=0.02, confidence=0.95)
    with pytest.raises(InputError, match=r"success: must be a number in \(0, 1\)"):
        acceptance_level(success=1.5, confidence=0.95)
    base = {"check": [{"name": "c", "column": "x", "op": "<=", "value": 1.0, "reason": "r"}]}
    r = requirements_from_dict({**base, "acceptance": {"success": 0.9973, "confidence": 0.9}})
    assert r.acceptance == pytest.approx((P3S, 0.9))
    for acc, word in (
        ({"success": 0.99, "max_failure_rate": 0.02, "confidence": 0.9}, "disagree"),
        ({"success": 0.99}, "confidence: missing"),
        ({"confidence": 0.9}, "give success"),
        ({"success": 0.99, "confidence": 0.9, "sigma": 3}, "sigma"),
    ):
        with pytest.raises(InputError, match=word):
            requirements_from_dict({**base, "acceptance": acc}, "r.toml")
    # the shipped requirements carry the field's level; the caller's level wins, then [acceptance]
    shipped = load_requirements(REQ)
    assert shipped.acceptance == pytest.approx((P3S, 0.90), rel=1e-12)
    assert verdict_level(shipped) == pytest.approx((P3S, 0.90), rel=1e-12)
    assert verdict_level(shipped, success=0.99) == pytest.approx((0.01, 0.90))
    assert verdict_level(r.__class__(path="x", criteria=r.criteria)) == (0.01, 0.95)  # no [acceptance]


def test_check_uses_the_requirements_level(tmp_path):
    camp = make_fake_campaign(tmp_path / "runs" / "p", 60, n_t=11, chunk_size=30)
    res = check(camp["path"], REQ, print_table=False)
    assert (res.max_failure_rate, res.confidence) == pytest.approx((P3S, 0.90), rel=1e-12)
    res2 = check(camp["path"], REQ, success=0.95, confidence=0.5, print_table=False)
    assert (res2.max_failure_rate, res2.confidence) == pytest.approx((0.05, 0.5))
    with pytest.raises(InputError, match="disagree"):
        check(camp["path"], REQ, 0.01, success=0.9, print_table=False)


def test_plan_cli_and_the_warning(capsys):
    assert cli_main(["plan"]) == 0
    out = capsys.readouterr().out
    assert "99.73 % success / 90 % confidence" in out
    for k, n in ((0, 852), (1, 1440), (2, 1970), (3, 2473)):
        assert f"{k:>10}  {n:>7}" in out
    assert cli_main(["plan", "--success", "0.99", "--confidence", "0.95", "-n", "5000"]) == 0
    assert "at most 38 failing runs PASS" in capsys.readouterr().out
    assert cli_main(["plan", "--success", "0.99", "--max-failure-rate", "0.02"]) == 2
    assert "disagree" in capsys.readouterr().err
    msg = cannot_pass_warning(200, P3S, 0.90)
    assert "200 runs cannot reach PASS" in msg and ">= 852 runs" in msg
    assert cannot_pass_warning(852, P3S, 0.90) is None
    seq = cannot_pass_warning(852, P3S, 0.90, sequential=True)  # the anytime-valid test needs more
    assert seq is not None and "sequential" in seq
