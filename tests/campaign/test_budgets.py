"""Per-run budgets are deterministic counts inside the integrators (RHS evaluations, located events):
the same run gets the same status on any machine; they come from the case and from `mc run --run-budget`,
are part of the campaign's identity, and the nominal program (SciPy DOP853) is bounded the same way."""

from __future__ import annotations

import json
import time

import pytest

from mc.campaign import read_manifest, read_summary, rerun, run_campaign
from mc.campaign.api import parse_run_budget
from mc.campaign.execute import CampaignError
from mc.cli import main
from mc.status import MAX_RHS_EVALS, TOO_MANY_EVENTS
from mc.model.case import Case


def _simulate_json(capsys, *sets):
    argv = ["simulate", "--case", "nominal", "--json"]
    for s in sets:
        argv += ["--set", s]
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_rhs_and_event_budgets_end_the_run_with_their_status(capsys):
    a = _simulate_json(capsys, "max_rhs_evals=20000")
    b = _simulate_json(capsys, "max_rhs_evals=2e4")  # a TOML float that is an integer is accepted
    assert a["status"] == MAX_RHS_EVALS and "max_rhs_evals" in a["fail_reason"] and a["rhs_evals"] <= 20000
    assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}
    e = _simulate_json(capsys, "max_events=5")
    assert e["status"] == TOO_MANY_EVENTS and e["events"] <= 6


def test_defaults_sit_well_above_the_built_in_cases():
    c = Case()
    assert c.max_rhs_evals >= 10 * 2.7e6 and c.max_events >= 10 * 1.1e5 and c.nominal_max_rhs_evals >= 5 * 1.1e5


@pytest.mark.parametrize("sets", [["thrust_N=[1e6,1e6,1e6]"], ["L_d_m=0.3"]])
def test_nominal_program_is_bounded_with_a_one_line_error(capsys, sets):
    argv = ["nominal", "--case", "nominal", "--set", "nominal_max_rhs_evals=20000"]
    for s in sets:
        argv += ["--set", s]
    t0 = time.perf_counter()
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "nominal_max_rhs_evals" in err and "exhausted" in err
    assert time.perf_counter() - t0 < 20


@pytest.mark.parametrize(
    "text,expect",
    [
        (None, {}),
        ("5e6", {"max_rhs_evals": 5_000_000}),
        ("rhs=1000,events=7", {"max_rhs_evals": 1000, "max_events": 7}),
        (300, {"max_rhs_evals": 300}),
    ],
)
def test_parse_run_budget(text, expect):
    assert parse_run_budget(text) == expect


@pytest.mark.parametrize("text", ["-1", "rhs=0", "1.5", "seconds=3", "rhs=abc", "inf"])
def test_parse_run_budget_refuses(text):
    with pytest.raises(CampaignError, match="--run-budget"):
        parse_run_budget(text)


def test_campaign_budget_is_in_the_identity_and_rerun_reproduces_it(tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n')
    out = tmp_path / "c"
    run_campaign(spec, 2, out, seed=1, run_budget="rhs=20000", progress="none")
    s = read_summary(out)
    assert list(s["status"]) == [MAX_RHS_EVALS, MAX_RHS_EVALS]
    man = read_manifest(out)
    assert man["base_case"]["max_rhs_evals"] == 20000 and man["execution"]["run_budget"]["max_rhs_evals"] == 20000
    row, again = rerun(out, 1)
    assert again.summary["status"] == MAX_RHS_EVALS and again.summary["rhs_evals"] == row["rhs_evals"]
    with pytest.raises(CampaignError, match="--run-budget: the campaign was made with --run-budget rhs=20000"):
        run_campaign(spec, 2, out, seed=1, run_budget="rhs=30000", progress="none", resume=True)


def test_nominal_run_is_stored_with_its_history_when_the_runs_keep_none(tmp_path):
    """`mc run --history none` keeps no run histories, but the campaign's nominal run (the report's
    overlay) is flown with its history: before, it was stored as status 103 'history lacks t'."""
    spec = tmp_path / "spec.toml"
    spec.write_text('base = "nominal"\n[params]\nt_e_s = { dist = "uniform", half_width = 1 }\n')
    out = tmp_path / "c"
    run_campaign(spec, 1, out, seed=1, history="none", progress="none")
    nom = read_manifest(out)["nominal"]
    assert nom["status"] == 0, nom["fail_reason"]
    assert nom["history"] is not None and (out / nom["history"]["file"]).is_file()
