"""Fail fast (issue 26): a nominal program that does not deploy the formation is refused, in one line with
exit 1 and the reason, by ``mc nominal`` and before the first run of ``mc run``, ``mc sweep`` and
``mc pipeline``; nothing is written.

The reproducer of the issue: the shipped ``deployable`` program with masses 12/10/8 kg ends with sides
493.7, 44.0 and 489.1 m and t99 = nan (measured with ``mc nominal``; the 1 % formed band is 495..505 m).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from mc.cli import main
from mc.errors import EXIT_NOT_PASS, NotDeployed
from mc.model.nominal import FORMED_SIDE_TOL_REL, NominalSummary, deployment_problem

HEAVY = "masses_kg=[12,10,8]"

_OK = NominalSummary(
    tau_e=0.1,
    t_e_s=150.0,
    l_te_m=350.0,
    thetadot_te=0.03,
    omega_final=0.015,
    omega_final_rel=0.014,
    omega_final_analytic=0.015,
    omega_final_analytic_literal=0.014,
    t99_s=480.0,
    tension_max_N=1.5,
    propellant_kg=0.02,
    aperiodic=True,
    aperiodicity_ratio=0.01,
    aperiodicity_message="",
    ldot_min_after_te_mps=0.0,
    l_final_m=(500.0, 500.0, 500.0),
    closed_form_max_rel_err_l=0.0,
    closed_form_max_rel_err_omega=0.0,
)


def test_a_deploying_program_passes_and_the_band_is_the_formed_rule():
    from mc.model.simulate import SIDE_TOL_REL

    assert SIDE_TOL_REL == FORMED_SIDE_TOL_REL  # one tolerance for the runs and their program
    assert deployment_problem(_OK, 500.0) is None
    edge = dataclasses.replace(_OK, l_final_m=(495.0, 500.0, 500.0))  # exactly on the 1 % band
    assert deployment_problem(edge, 500.0) is None


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"l_final_m": (500.0, 44.0, 500.0)}, ["side 2 ends at 44.0 m", "disagree by 456.0 m"]),
        ({"t99_s": math.nan}, ["t99 = nan"]),
        ({"l_final_m": (500.0, 500.0, 29.8), "t99_s": 483.7}, ["side 3 ends at 29.8 m"]),  # reached, collapsed
        ({"l_final_m": (496.0, 504.5, 500.0)}, ["disagree by 8.5 m (> 5 m)"]),  # each in band, apart
    ],
)
def test_each_reason_is_named(change, words):
    why = deployment_problem(dataclasses.replace(_OK, **change), 500.0)
    assert why is not None and "\n" not in why
    for w in words:
        assert w in why


def test_mc_nominal_refuses_the_reproducer_in_one_line(tmp_path, capsys):
    out = tmp_path / "p.parquet"
    rc = main(["nominal", "--case", "deployable", "--set", HEAVY, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == EXIT_NOT_PASS == 1
    assert len(err.strip().splitlines()) == 1
    assert "does not deploy" in err and "44.0" in err and "t99 = nan" in err
    assert not out.exists()


def _heavy_case(tmp_path):
    p = tmp_path / "heavy.toml"
    p.write_text('base = "deployable"\nname = "heavy"\nmasses_kg = [12.0, 10.0, 8.0]\n')
    return p


def test_mc_run_refuses_before_the_first_run(tmp_path, capsys):
    out = tmp_path / "runs" / "x"
    rc = main(["run", "dispersions/default.toml", "-n", "4", "--out", str(out), "--base", str(_heavy_case(tmp_path))])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "base case 'heavy'" in err and "does not deploy" in err
    assert not out.exists() and not out.parent.exists()


def test_run_campaign_raises_not_deployed(tmp_path):
    from mc.campaign import run_campaign

    with pytest.raises(NotDeployed, match="does not deploy"):
        run_campaign("dispersions/default.toml", 4, tmp_path / "c", base=str(_heavy_case(tmp_path)))
    assert not (tmp_path / "c").exists()


def test_mc_pipeline_refuses_before_the_first_stage(tmp_path, capsys):
    pipe = tmp_path / "p.toml"
    out = tmp_path / "runs"
    pipe.write_text(
        'name = "heavy"\nstages = ["run", "check"]\n'
        f'[run]\nspec = "{Path("dispersions/default.toml").resolve()}"\nn = 4\nout = "{out}"\nbase = "{_heavy_case(tmp_path)}"\n'
        f'[check]\ncampaign = "{out}"\nmax_failure_rate = 0.1\n'
    )
    rc = main(["pipeline", str(pipe)])
    err = capsys.readouterr().err
    assert rc == 1, err
    assert "does not deploy" in err
    assert not out.exists()


def test_sweep_checks_every_point_before_any_run(tmp_path):
    from mc.campaign.sweep_run import check_sweep_programs, parse_sweep

    text = (
        f'dispersions = "{Path("dispersions/default.toml").resolve()}"\nn = 4\nbase = "deployable"\n'
        f'requirements = "{Path("pipelines/requirements.toml").resolve()}"\nmax_failure_rate = 0.1\n'
        '[design]\nkind = "grid"\n[design.params.masses_kg]\nvalues = [[10.0, 10.0, 10.0], [12.0, 10.0, 8.0]]\n'
    )
    sw = parse_sweep(text, origin=str(tmp_path / "s.toml"))
    with pytest.raises(NotDeployed, match=r"point 2 .*does not deploy"):
        check_sweep_programs(sw)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["tension_floor", "deployable", "deployable_reel", "reel_force_limit"])
def test_every_shipped_sweep_point_deploys(name):
    """~25 nominal programs in all (~1 min): the shipped sweeps pass their own fail-fast check."""
    from mc.campaign.sweep_run import check_sweep_programs, load_sweep

    check_sweep_programs(load_sweep(Path("sweeps") / f"{name}.toml"))
