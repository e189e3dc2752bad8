"""Nominal program (planar Lagrange model, Zabolotnov & Chen 2023 sections 2-3)."""

import math

import numpy as np
import pytest

from mc.model.case import load_case
from mc.model.nominal import aperiodicity, closed_form_after_cutoff, compute_nominal, initial_state_planar, _make_rhs


@pytest.fixture(scope="module")
def case():
    return load_case("paper_table")


@pytest.fixture(scope="module")
def prog(case):
    return compute_nominal(case)


def test_cutoff_tau_matches_paper(prog):
    # Paper, section 6: engines cut off at tau = 0.17 (Fig. 4, tau = omega t).
    assert abs(prog.summary.tau_e - 0.17) <= 0.01


def test_all_tethers_reach_Ld(prog, case):
    # Table 1: L_d = 0.5 km; every side within 0.1 % of L_d at the end of the program
    assert np.all(np.abs(prog.l_m[-1] - case.L_d_m) < 5e-4 * case.L_d_m)
    assert prog.summary.t99_s < 600.0


def test_brake_only_after_cutoff_until_settled(prog, case):
    # (3.7) aperiodic approach: l' > 0 after t_e while the sides are more than 5 cm short of L_d.
    # Closer than that, the gravity-gradient deformation (neglected in (3.3)) makes l' oscillate at
    # the 1e-4 m/s level (docs/MODEL.md D6).
    after = prog.t_s >= case.t_e_s
    far = np.all(prog.l_m < case.L_d_m - 0.05, axis=1) & after
    assert far.sum() > 1000
    assert np.all(prog.ldot_mps[far] > 0)
    assert prog.ldot_mps[after].min() > -1e-3


def test_final_spin_matches_paper(prog):
    # Paper, section 6: final spin "approximately 0.015 1/s". It is the rate relative to the orbital
    # frame (theta'), decision D3; the absolute rate is theta' + omega_orb.
    s = prog.summary
    assert s.omega_final_rel == pytest.approx(0.015, rel=0.10)
    assert s.omega_final == pytest.approx(0.015, rel=0.10)
    assert s.omega_final - s.omega_final_rel == pytest.approx(1.10678e-3, rel=1e-4)


def test_propellant_matches_paper(prog):
    # Paper, end of section 3: 0.023 kg for three engines with I_y = 20 km/s, F = 1 N.
    assert prog.summary.propellant_kg == pytest.approx(0.023, rel=0.05)


def test_closed_form_after_cutoff(prog, case):
    # (3.5)-(3.6) against the numerical solution, 1e-4 relative in l and in the spin
    s = prog.summary
    assert s.closed_form_max_rel_err_l < 1e-4
    assert s.closed_form_max_rel_err_omega < 1e-4
    # limit rate (3.8) against the final numerical spin
    assert s.omega_final_analytic == pytest.approx(s.omega_final, rel=1e-4)


def test_symmetric_case_reduces_to_3_3_and_3_4(case):
    """In the symmetric case with zero thrust the Hill-frame model gives
    Delta l'' = -9 (p Delta l + w Delta l')/m (3.3) and Omega' = -2 l' Omega / l (3.4, absolute spin),
    up to the gravity-gradient terms O(omega^2 l) that (3.3) neglects."""
    rhs, sides = _make_rhs(case)
    w = case.omega_orb_radps
    l, ld, Om = 480.0, 0.3, 0.02  # tension floor T_min inactive here
    rng = np.random.default_rng(1)
    for th0 in rng.uniform(0, 2 * math.pi, 5):
        r = l / math.sqrt(3)
        ang = th0 - math.pi / 2 - math.pi / 6 + np.array([0, 2, 4]) * math.pi / 3
        P = r * np.stack([np.cos(ang), np.sin(ang)], 1)
        # velocity: radial expansion + rigid rotation (Om - w) in the orbital frame
        V = (ld / math.sqrt(3)) * P / r + (Om - w) * np.stack([-P[:, 1], P[:, 0]], 1)
        y = np.concatenate([P.ravel(), V.ravel()])
        l_, ld_, th_, thd_, T_ = sides(y[None, :])
        assert np.allclose(l_, l) and np.allclose(ld_, ld) and np.allclose(thd_, Om - w)
        h = 1e-4
        yp = y + h * rhs(0, y, 0)
        yp = yp + 0.5 * h * (rhs(h, yp, 0) - rhs(0, y, 0))  # Heun step for second-order accuracy
        lp, ldp, _, thdp, _ = sides(yp[None, :])
        ldd = (ldp[0] - ld_[0]) / h
        Omd = (thdp[0] - thd_[0]) / h
        m = case.m_total_kg
        ldd_33 = -9 * (case.p_kgps2 * (l - case.L_d_m) + case.w_kgps * ld) / m
        Omd_34 = -2 * ld * Om / l
        grav = 3 * w * w * l  # size of the neglected gravity-gradient terms
        assert np.allclose(ldd, ldd_33, atol=grav + 1e-6)
        assert np.allclose(Omd, Omd_34, atol=3 * w * w + 1e-8)


def test_aperiodicity_condition_and_table_reading():
    # (3.7) with m = 30 kg: Table 1 as printed (p = 15, w = 0.15) gives 4mp/(9w^2) = 8889 -> violated;
    # the swapped reading p = 0.15, w = 15 gives 0.00889 -> holds (decision D1).
    c = load_case("paper_table")
    assert aperiodicity(c).holds and aperiodicity(c).ratio == pytest.approx(0.0088889, rel=1e-4)
    lit = c.replace(p_kgps2=15.0, w_kgps=0.15)
    a = aperiodicity(lit)
    assert not a.holds and a.ratio == pytest.approx(8888.89, rel=1e-4)
    assert "4 m p/(9 w^2)" in a.message
    with pytest.raises(ValueError):
        closed_form_after_cutoff([0.0], 0.0, -1.0, 0.0, 0.01, lit)


def test_momentum_of_initial_state(case):
    y = initial_state_planar(case.replace(masses_kg=(8.0, 10.0, 12.0)))
    m = np.array([8.0, 10.0, 12.0])
    P = y[:6].reshape(3, 2)
    V = y[6:].reshape(3, 2)
    assert np.allclose((m[:, None] * P).sum(0), 0, atol=1e-12)
    assert np.allclose((m[:, None] * V).sum(0), 0, atol=1e-12)


def test_unequal_masses_program_is_sensible():
    c = load_case("paper_table").replace(masses_kg=(8.0, 10.0, 12.0))
    prog = compute_nominal(c)
    assert np.all(np.abs(prog.l_m[-1] - c.L_d_m) < 1.0)  # still deploys to L_d
    assert np.all(prog.T_N > 0)
    assert 0.012 < prog.summary.omega_final_rel < 0.02


def test_parquet_roundtrip(prog, tmp_path):
    import json
    import pyarrow.parquet as pq

    path = tmp_path / "prog.parquet"
    prog.write_parquet(path)
    t = pq.read_table(path)
    meta = t.schema.metadata
    assert json.loads(meta[b"tether_mc.case"])["name"] == "paper_table"
    assert json.loads(meta[b"tether_mc.summary"])["tau_e"] == pytest.approx(prog.summary.tau_e)
    assert np.allclose(t.column("l_1_m").to_numpy(), prog.l_m[:, 0])


def test_requirements_omega_nominal_is_the_nominal_programs():
    # pipelines/requirements.toml's final_spin criterion is centred on the campaign's own nominal program
    # (nominal.omega_final, issue 26): resolved for case `nominal`, it is that program's final spin
    import dataclasses
    from pathlib import Path

    from mc.analysis.requirements import load_requirements
    from mc.campaign.spec import case_to_dict

    req = load_requirements(Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml")
    assert req.raw_param("omega_nominal") == "nominal.omega_final"
    case = load_case("nominal")
    prog = compute_nominal(case)
    ctx = {"case": case_to_dict(case), "nominal": dataclasses.asdict(prog.summary)}
    assert req.resolve(ctx).parameters["omega_nominal"] == pytest.approx(prog.summary.omega_final, rel=1e-12)
