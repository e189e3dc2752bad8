"""Dispersion specs and sampling designs (mc.campaign.spec, mc.campaign.sampling)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from mc.model.case import CaseError, builtin_case_names
from mc.campaign import case_for_run, load_spec, n_runs, run_campaign, sample, unit_design
from mc.campaign.fake import FakeRunner
from mc.campaign.spec import SpecError

ROOT = Path(__file__).resolve().parents[2]
BASE = "nominal" if "nominal" in builtin_case_names() else "paper_table"


def write(tmp_path, body: str, name="spec.toml", base=BASE) -> Path:
    p = tmp_path / name
    p.write_text(f'base = "{base}"\n' + body)
    return p


# --- shipped specs --------------------------------------------------------------------------------
def test_shipped_default_spec_parses_and_samples():
    s = load_spec(ROOT / "dispersions" / "default.toml", base=BASE)
    df = sample(s, 1, 64, "lhs")
    assert len(df) == 64 and df["run_id"].tolist() == list(range(64))
    for col in ("masses_kg_1", "omega0_radps_3", "cm_offset_dir_2_x", "E_Pa", "t_e_s", "thrust_N_2"):
        assert col in df
    # every row makes a valid Case
    for i in range(0, 64, 9):
        case_for_run(s, df.iloc[i])
    assert abs(df["masses_kg_1"].std() / df["masses_kg_1"].mean() - 0.01) < 0.003
    assert (df["t_e_s"] - s.base.t_e_s).abs().max() <= 1.0


def test_shipped_paper_perturbed_spec():
    s = load_spec(ROOT / "dispersions" / "paper_perturbed.toml")
    assert s.base.name == "paper_perturbed" and s.base.program_case == "nominal"
    assert s.base.omega0_radps == (0.1, -0.1, 0.1)
    df = sample(s, None, 4)
    c = case_for_run(s, df.iloc[2])
    assert c.masses_kg == (8.0, 10.0, 12.0) and c.dD_over_D == (0.1, 0.1, 0.1) and c.inertia_asym == (0.1,) * 3
    d = np.asarray(c.cm_offset_dir)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert c.name == "paper_perturbed#2"


# --- validation: one-line errors naming file and key, nothing written --------------------------------
BAD = [
    ('[params.no_such_field]\ndist = "fixed"\nvalue = 1\n', "params.no_such_field", "unknown parameter"),
    ('[params.E_Pa]\ndist = "normal"\nsigma_rel = 0.05\nlow = 1e9\nspread = 3\n', "params.E_Pa.spread", "unknown key"),
    ('[params.masses_kg]\ndist = "uniform"\nlow = [9, 9]\nhigh = 11\n', "params.masses_kg.low", "list of 3"),
    ('[params.masses_kg]\ndist = "fixed"\nvalue = [9, 9]\n', "params.masses_kg", "list of 3"),
    ('[params.E_Pa]\ndist = "normal"\nsigma = -1e9\nlow = 1e9\n', "params.E_Pa.sigma", ">= 0"),
    ('[params.E_Pa]\ndist = "uniform"\nlow = 3e10\nhigh = 2e10\n', "params.E_Pa.low", "low must be < high"),
    ('[params.E_Pa]\ndist = "normal"\nsigma = 1e9\nlow = 3e10\nhigh = 3e10\n', "params.E_Pa.low", "low must be < high"),
    ('[params.masses_kg]\ndist = "normal"\nsigma = 0.1\n', "params.masses_kg", "can be drawn <= 0"),
    ('[params.L_d_m]\ndist = "normal"\nsigma = 10\nlow = 0\nhigh = 600\n', "params.L_d_m", "can be drawn <= 0"),
    ('[params.L_d_m]\ndist = "uniform"\nlow = -1\nhigh = 600\n', "params.L_d_m", "can be drawn <= 0"),
    ('[params.thrust_N]\ndist = "normal"\nsigma = 0.1\nlow = -0.5\n', "params.thrust_N", "can be drawn < 0"),
    ('[params.dD_over_D]\ndist = "uniform"\nlow = 0\nhigh = 0.6\n', "params.dD_over_D", ">= 0.5"),
    ('[params.E_Pa]\ndist = "gamma"\n', "params.E_Pa.dist", "unknown distribution"),
    ("[params.E_Pa]\nsigma = 1\n", "params.E_Pa.dist", "missing"),
    ('[params.masses_kg]\ndist = "sphere"\n', "params.masses_kg.dist", "per-satellite"),
    ('[params.cm_offset_dir]\ndist = "cone"\n', "params.cm_offset_dir.half_angle_deg", "half-angle"),
    ('[params.cm_offset_dir]\ndist = "sphere"\naxis = [0, 0, 0]\n', "params.cm_offset_dir", "unknown key"),
    ('[params.E_Pa]\ndist = "normal"\nsigma = 1e9\nsigma3 = 3e9\nlow = 1e9\n', "params.E_Pa", "exactly one of"),
    ('[params.t_e_s]\ndist = "uniform"\nlow = 100\nhigh = 2500\n', "params.t_e_s", "t_end_s"),
    ('[params.n_out]\ndist = "uniform"\nlow = 10\nhigh = 20\n', "params.n_out.dist", 'only dist = "fixed"'),
    ('[params.dv_r1_mps]\ndist = "cone"\nhalf_angle_deg = 10\n', "params.dv_r1_mps.axis", "explicit axis"),
    (
        '[params.dv_r1_mps]\ndist = "sphere"\nmagnitude = { dist = "normal", mean = 0.005, sigma = 0.001 }\n',
        "params.dv_r1_mps.magnitude",
        "drawn < 0",
    ),
    ('design = "grid"\n', "design", "expected one of"),
    ("colour = 3\n", "spec.colour", "unknown key"),
    (
        '[params.E_Pa]\ndist = "normal"\nsigma_rel = 0.05\ntruncate_sigma = 3\n[[correlation]]\na = "E_Pa"\n'
        'b = "m_e_kg"\nrho = 0.5\n',
        "correlation[0].b",
        "not a dispersed",
    ),
    ("[params\n", "", "invalid TOML"),
    # a program-design parameter would never reach the simulator (every run flies the base program)
    ('[params.T_min_N]\ndist = "uniform"\nlow = 0.1\nhigh = 0.3\n', "params.T_min_N", "nominal program only"),
]


@pytest.mark.parametrize("body,key,reason", BAD, ids=[b[1] + ":" + b[2] for b in BAD])
def test_bad_spec_one_line_error_and_nothing_written(tmp_path, body, key, reason):
    p = write(tmp_path, body)
    with pytest.raises(SpecError) as ei:
        load_spec(p)
    msg = str(ei.value)
    assert "\n" not in msg
    assert msg.startswith(f"{p}: "), msg
    assert key in msg and reason in msg, msg
    assert isinstance(ei.value, CaseError)
    out = tmp_path / "out"
    with pytest.raises(CaseError):
        run_campaign(p, 4, out, runner=FakeRunner(), progress="none")
    assert not out.exists()


def test_bad_base_case(tmp_path):
    p = write(tmp_path, "", base="no_such_case")
    with pytest.raises(SpecError, match=r"spec.toml: base: "):
        load_spec(p)


def test_cli_bad_spec_exit_2(tmp_path, capsys):
    from mc.cli import main

    p = write(tmp_path, '[params.masses_kg]\ndist = "normal"\nsigma = 0.1\n')
    rc = main(["run", str(p), "-n", "3", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "params.masses_kg" in err
    assert not (tmp_path / "o").exists()


# --- distributions ------------------------------------------------------------------------------------
def test_truncated_normal_within_bounds_not_clipped(tmp_path):
    p = write(tmp_path, '[params.E_Pa]\ndist = "normal"\nmean = 25e9\nsigma = 2e9\nlow = 23e9\nhigh = 30e9\n')
    s = load_spec(p)
    x = sample(s, 3, 20000, "random")["E_Pa"].to_numpy()
    assert x.min() > 23e9 and x.max() < 30e9
    # no mass at the bounds: a clipped normal would put P(X < low) = 16 % exactly on 23e9
    assert np.sum(x < 23e9 + 1e6) < 0.002 * x.size
    a, b = (23e9 - 25e9) / 2e9, (30e9 - 25e9) / 2e9
    assert stats.kstest(x, stats.truncnorm(a, b, loc=25e9, scale=2e9).cdf).pvalue > 1e-3
    # the density near the lower bound matches the truncated normal (not a spike)
    frac = np.mean(x < 23.2e9)
    expect = stats.truncnorm(a, b, loc=25e9, scale=2e9).cdf(23.2e9)
    assert abs(frac - expect) < 4 * math.sqrt(expect / x.size)


def test_sigma_forms_and_mean_default(tmp_path):
    p = write(
        tmp_path,
        '[params]\nE_Pa = { dist = "normal", sigma3_rel = 0.15, truncate_sigma = 3 }\n'
        'm_e_kg = { dist = "normal", sigma3 = 0.03, low = 0.1 }\n'
        'w_g_kgps = { dist = "uniform", half_width_rel = 0.1 }\n',
    )
    s = load_spec(p)
    e, me, w = (s.params[i].comps[0] for i in range(3))
    assert e.mean == s.base.E_Pa and math.isclose(e.sigma, 0.05 * s.base.E_Pa)
    assert math.isclose(e.low, s.base.E_Pa * 0.85) and math.isclose(e.high, s.base.E_Pa * 1.15)
    assert me.mean == s.base.m_e_kg and math.isclose(me.sigma, 0.01)
    assert math.isclose(w.low, 0.9 * s.base.w_g_kgps) and math.isclose(w.high, 1.1 * s.base.w_g_kgps)


def test_sphere_directions_uniform(tmp_path):
    s = load_spec(write(tmp_path, '[params.cm_offset_dir]\ndist = "sphere"\n'))
    for design in ("random", "sobol"):
        df = sample(s, 11, 4000, design)
        v = df[[f"cm_offset_dir_1_{c}" for c in "xyz"]].to_numpy()
        assert np.allclose(np.linalg.norm(v, axis=1), 1.0)
        assert np.all(np.abs(v.mean(axis=0)) < 4.0 / math.sqrt(3 * 4000))
        assert stats.kstest(v[:, 2], stats.uniform(-1, 2).cdf).pvalue > 1e-3
        assert stats.kstest(np.arctan2(v[:, 1], v[:, 0]), stats.uniform(-math.pi, 2 * math.pi).cdf).pvalue > 1e-3
        # satellites independent
        v2 = df[[f"cm_offset_dir_2_{c}" for c in "xyz"]].to_numpy()
        assert abs(np.mean(np.sum(v * v2, axis=1))) < 0.06


def test_cone_and_magnitude(tmp_path):
    s = load_spec(
        write(
            tmp_path,
            '[params.dv_r1_mps]\ndist = "cone"\naxis = [1, 0, 0]\nhalf_angle_deg = 20\n'
            'magnitude = { dist = "uniform", low = 0.001, high = 0.005 }\n',
        )
    )
    df = sample(s, 2, 3000)
    v = df[["dv_r1_mps_1", "dv_r1_mps_2", "dv_r1_mps_3"]].to_numpy()
    mag = np.linalg.norm(v, axis=1)
    assert mag.min() >= 0.001 and mag.max() <= 0.005
    cosang = v[:, 0] / mag
    assert cosang.min() >= math.cos(math.radians(20)) - 1e-12
    # uniform on the cap: cos(angle) uniform on [cos 20deg, 1]
    c0 = math.cos(math.radians(20))
    assert stats.kstest(cosang, stats.uniform(c0, 1 - c0).cdf).pvalue > 1e-3


def test_shared_versus_per_satellite(tmp_path):
    s = load_spec(
        write(
            tmp_path,
            '[params]\nthrust_N = { dist = "normal", sigma_rel = 0.02, truncate_sigma = 3, '
            'shared = true }\nphi_deg = { dist = "normal", sigma = 1, truncate_sigma = 3 }\n',
        )
    )
    assert s.dimension == 4  # one shared thrust draw + three phi draws
    df = sample(s, 5, 50)
    assert (df["thrust_N_1"] == df["thrust_N_2"]).all() and (df["thrust_N_2"] == df["thrust_N_3"]).all()
    assert (df["phi_deg_1"] != df["phi_deg_2"]).all()


def test_per_axis_vector_normal(tmp_path):
    s = load_spec(
        write(
            tmp_path,
            '[params.omega0_radps]\ndist = "normal_per_axis"\nmean = [0, 0, 0.1]\nsigma = [0.005, 0.005, 0.01]\n',
        )
    )
    df = sample(s, 0, 8000)
    sd = df[["omega0_radps_1", "omega0_radps_2", "omega0_radps_3"]].std().to_numpy()
    assert np.allclose(sd, [0.005, 0.005, 0.01], rtol=0.05)
    assert abs(df["omega0_radps_3"].mean() - 0.1) < 0.001


# --- designs ------------------------------------------------------------------------------------------
SPEC3 = (
    '[params]\nmasses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }\n'
    'E_Pa = { dist = "uniform", half_width_rel = 0.05 }\ncm_offset_dir = { dist = "sphere" }\n'
)


def test_random_design_row_depends_only_on_seed_and_id(tmp_path):
    s = load_spec(write(tmp_path, SPEC3))
    a, b = sample(s, 7, 10, "random"), sample(s, 7, 50, "random")
    assert a.equals(b.iloc[:10])
    assert not a.equals(sample(s, 8, 10, "random"))


@pytest.mark.parametrize("design", ["lhs", "sobol"])
def test_qmc_designs_reproducible(tmp_path, design):
    s = load_spec(write(tmp_path, SPEC3))
    a, b = sample(s, 3, 64, design), sample(s, 3, 64, design)
    assert a.equals(b) and not a.equals(sample(s, 4, 64, design))
    U = unit_design(s, 3, 64, design)
    assert U.shape == (64, s.dimension) and U.min() >= 0 and U.max() < 1
    if design == "lhs":  # one point per stratum in every column
        for j in range(U.shape[1]):
            assert sorted(np.floor(U[:, j] * 64).astype(int)) == list(range(64))


def test_saltelli_design(tmp_path):
    s = load_spec(write(tmp_path, SPEC3))
    groups = 3 + 1 + 3  # masses per satellite, E, one direction group per satellite
    assert n_runs(s, 16, "saltelli") == 16 * (groups + 2)
    assert len(sample(s, 0, 16, "saltelli")) == 16 * (groups + 2)
    with pytest.raises(SpecError, match="power of 2"):
        sample(s, 0, 12, "saltelli")


def test_iman_conover_rank_correlation(tmp_path):
    body = (
        '[params]\nE_Pa = { dist = "normal", sigma_rel = 0.05, truncate_sigma = 3 }\n'
        'm_e_kg = { dist = "uniform", half_width_rel = 0.1 }\nt_e_s = { dist = "uniform", half_width = 1 }\n'
        '[[correlation]]\na = "E_Pa"\nb = "m_e_kg"\nrho = 0.7\n'
    )
    s = load_spec(write(tmp_path, body))
    plain = load_spec(write(tmp_path, body.split("[[correlation]]")[0], name="plain.toml"))
    for design in ("random", "lhs"):
        df, df0 = sample(s, 1, 2000, design), sample(plain, 1, 2000, design)
        rho = stats.spearmanr(df["E_Pa"], df["m_e_kg"]).statistic
        assert abs(rho - 0.7) < 0.05
        assert abs(stats.spearmanr(df["E_Pa"], df["t_e_s"]).statistic) < 0.1
        for c in ("E_Pa", "m_e_kg", "t_e_s"):  # marginals kept exactly (columns only permuted)
            assert np.array_equal(np.sort(df[c]), np.sort(df0[c]))
    bad = body.replace(
        "rho = 0.7",
        'rho = 0.7\n[[correlation]]\na = "E_Pa"\nb = "t_e_s"\nrho = 0.9\n'
        '[[correlation]]\na = "m_e_kg"\nb = "t_e_s"\nrho = -0.9',
    )
    with pytest.raises(SpecError, match="positive definite"):
        load_spec(write(tmp_path, bad, name="bad.toml"))


def test_relative_sigma_needs_nonzero_mean(tmp_path):
    p = write(tmp_path, '[params.dv_r1_mps]\ndist = "normal"\nsigma_rel = 0.1\n')
    with pytest.raises(SpecError, match=r"params.dv_r1_mps.sigma_rel: a relative sigma needs a non-zero mean"):
        load_spec(p)


from hypothesis import assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from mc.campaign.spec import ScalarDistribution  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(
    mean=st.floats(-1e3, 1e3),
    sigma=st.floats(1e-6, 1e3),
    lo=st.floats(0.0, 6.0),
    hi=st.floats(0.0, 6.0),
    u=st.lists(st.floats(0.0, 1.0), min_size=1, max_size=20),
)
def test_truncnorm_ppf_within_bounds_and_monotone(mean, sigma, lo, hi, u):
    low, high = mean - lo * sigma, mean + hi * sigma
    assume(low < high)
    d = ScalarDistribution("normal", mean=mean, sigma=sigma, low=low, high=high)
    u = np.sort(np.asarray(u))
    x = d.ppf(u)
    assert np.all(x >= d.low) and np.all(x <= d.high)
    assert np.all(np.diff(x) >= -1e-9 * (abs(mean) + sigma))
