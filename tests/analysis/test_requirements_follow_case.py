"""Requirements that follow the case (issue 26): limits name the campaign's own quantities (``case.L_d_m``,
``nominal.omega_final``, ``rel_to``), the shipped file uses them, and ``mc check`` warns in one line when a
fixed limit disagrees with the campaign's case by more than its tolerance.

Synthetic campaigns (mc.campaign.fake.SyntheticRunner): their sides scatter 0.15 % around the case's L_d
and their "nominal program" spins at OMEGA_NOM_RADPS, so a 300 m campaign passes the shipped length check
and fails one written for 500 m, every run of it.
"""

from __future__ import annotations

import logging

import pytest

from mc.analysis.check import check
from mc.analysis.requirements import fixed_limit_disagreements, load_requirements, requirements_from_dict
from mc.campaign import run_campaign
from mc.campaign.fake import OMEGA_NOM_RADPS, SyntheticRunner
from mc.errors import InputError

SHIPPED = "pipelines/requirements.toml"
SPEC = """base = "{case}"
[params]
masses_kg = {{ dist = "normal", mean = 10.0, sigma = 0.2, truncate_sigma = 4 }}
"""


def _campaign(tmp_path, L_d_m: float, n: int = 40):
    case = tmp_path / f"case_{L_d_m:g}.toml"
    case.write_text(f'base = "deployable"\nname = "m{L_d_m:g}"\nL_d_m = {L_d_m}\n')
    spec = tmp_path / f"spec_{L_d_m:g}.toml"
    spec.write_text(SPEC.format(case=case))
    out = tmp_path / f"runs_{L_d_m:g}"
    run_campaign(spec, n, out, seed=1, runner=SyntheticRunner(seed=1), progress="none", history="none")
    return out


def _req(**check):
    c = dict(name="c", column="omega_final", op="within_rel", tol=0.2, reason="r")
    c.update(check)
    return {"check": [c]}


def test_references_are_resolved_from_the_context():
    r = requirements_from_dict({"parameters": {"L": "case.L_d_m"}, **_req(value="nominal.omega_final")}, "r.toml")
    assert r.refs == ("case.L_d_m", "nominal.omega_final")
    got = r.resolve({"case": {"L_d_m": 300.0}, "nominal": {"omega_final": 0.018}})
    assert got.refs == () and got.parameters["L"] == 300.0
    c = got.criterion("c")
    assert c.value == 0.018 and c.value_ref == "nominal.omega_final"
    assert c.thresholds() == pytest.approx([0.0144, 0.0216])


def test_rel_to_scales_a_factor():
    check = {"name": "c", "column": "omega_final", "op": "<=", "value": 1.25, "rel_to": "nominal.omega_final"}
    r = requirements_from_dict({"check": [{**check, "reason": "r"}]}, "r.toml")
    c = r.resolve({"nominal": {"omega_final": 0.02}}).criterion("c")
    assert c.value == pytest.approx(0.025) and "nominal.omega_final" in c.label
    only = requirements_from_dict(
        {"check": [{"name": "c", "column": "x", "op": ">=", "rel_to": "case.L_d_m", "reason": "r"}]}, "r.toml"
    )
    assert only.resolve({"case": {"L_d_m": 300.0}}).criterion("c").value == 300.0  # value defaults to 1


@pytest.mark.parametrize(
    ("ctx", "words"),
    [
        ({"case": {"L_d_m": 300.0}}, "has no nominal quantities"),
        ({"case": {}, "nominal": {}}, "has no 'L_d_m'"),
        ({"case": {"L_d_m": [1.0]}, "nominal": {}}, "not a finite number"),
    ],
)
def test_a_missing_quantity_names_file_key_and_where(ctx, words):
    r = requirements_from_dict({"parameters": {"L": "case.L_d_m"}, **_req(value="nominal.omega_final")}, "r.toml")
    with pytest.raises(InputError, match=words) as e:
        r.resolve(ctx, "campaign runs/x")
    assert str(e.value).startswith("r.toml: ") and "\n" not in str(e.value)


def test_shipped_requirements_follow_a_300_m_campaign(tmp_path, caplog):
    assert load_requirements(SHIPPED).refs == ("case.L_d_m", "nominal.omega_final")
    out = _campaign(tmp_path, 300.0)
    with caplog.at_level(logging.WARNING, logger="mc"):
        res = check(out, SHIPPED, 0.1, print_table=False)
    by = {c.name: c for c in res.criteria}
    assert by["tether_length"].k == 0 and by["final_spin"].k == 0
    assert "300" in by["tether_length"].label
    assert not [r for r in caplog.records if "disagrees" in r.getMessage()]


def test_a_fixed_500_m_limit_on_a_300_m_campaign_warns_in_one_line(tmp_path, caplog):
    fixed = tmp_path / "fixed.toml"
    text = open(SHIPPED).read().replace('"case.L_d_m"', "500.0").replace('"nominal.omega_final"', "0.01493")
    fixed.write_text(text)
    out = _campaign(tmp_path, 300.0)
    with caplog.at_level(logging.WARNING, logger="mc"):
        res = check(out, fixed, 0.1, print_table=False)
    assert {c.name: c for c in res.criteria}["tether_length"].k == 40  # every run "fails" the 500 m limit
    lines = [r.getMessage() for r in caplog.records if "disagrees" in r.getMessage()]
    assert len(lines) == 1 and "\n" not in lines[0]
    assert "check.tether_length" in lines[0] and "case.L_d_m = 300" in lines[0] and 'value = "case.L_d_m"' in lines[0]
    # the spin limit 0.01493 lies within 20 % of the synthetic program's 0.0151: no warning for it
    assert abs(0.01493 - OMEGA_NOM_RADPS) < 0.2 * 0.01493


def test_disagreement_needs_more_than_the_tolerance():
    r = requirements_from_dict(
        {
            "check": [
                {
                    "name": "len",
                    "columns": ["side_final_1"],
                    "op": "within_rel",
                    "value": 500.0,
                    "tol": 0.01,
                    "reason": "r",
                }
            ]
        },
        "r.toml",
    )
    assert fixed_limit_disagreements(r, {"case": {"L_d_m": 504.0}}) == []
    assert len(fixed_limit_disagreements(r, {"case": {"L_d_m": 506.0}})) == 1


def test_a_tolerance_bound_without_its_level_follows_the_acceptance_level():
    """A [[tolerance]] without coverage / confidence states its bound at [acceptance] (issue 26: the
    tolerance lines were a second place to edit); given ones are kept; no [acceptance]: 0.99 / 0.95."""
    tol = [{"column": "omega_final"}, {"column": "alpha_max_deg", "side": "upper", "coverage": 0.9}]
    acc = {"success": 0.9973, "confidence": 0.90}
    r = requirements_from_dict({**_req(value=0.015), "acceptance": acc, "tolerance": tol}, "r.toml")
    (a, b) = r.tolerances
    assert a.coverage == pytest.approx(0.9973, rel=1e-12) and a.confidence == 0.90
    assert b.coverage == 0.9 and b.confidence == 0.90
    (c,) = requirements_from_dict({**_req(value=0.015), "tolerance": tol[:1]}, "r.toml").tolerances
    assert (c.coverage, c.confidence) == (0.99, 0.95)
