"""Rank correlations, PRCC and Sobol indices (SALib on the Ishigami function)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tests.helpers.fake_campaign import make_fake_campaign, make_saltelli_campaign, restamp
from mc.errors import McError
from mc.cli import main as report_main
from mc.analysis.sensitivity import prcc, rank_correlations, sensitivity


def ishigami_indices(a=7.0, b=0.1):
    """Analytic first-order and total indices of the Ishigami function."""
    V = a**2 / 8 + b * math.pi**4 / 5 + b**2 * math.pi**8 / 18 + 0.5
    V1 = 0.5 * (1 + b * math.pi**4 / 5) ** 2
    V2 = a**2 / 8
    V13 = b**2 * math.pi**8 * (1 / 18 - 1 / 50)
    return np.array([V1, V2, 0.0]) / V, np.array([V1 + V13, V2, V13]) / V


def test_rank_correlations_match_scipy():
    rng = np.random.default_rng(3)
    X = rng.normal(size=(300, 4))
    y = 2 * X[:, 0] + np.exp(X[:, 1]) + 0.3 * rng.normal(size=300)
    rho = rank_correlations(X, y)
    for j in range(4):
        assert rho[j] == pytest.approx(stats.spearmanr(X[:, j], y).statistic, abs=1e-12)


def test_prcc_matches_residual_definition():
    rng = np.random.default_rng(4)
    X = rng.normal(size=(400, 3))
    X[:, 2] += 0.6 * X[:, 0]  # correlated inputs
    y = X[:, 0] + 0.5 * X[:, 1] ** 3 + 0.2 * rng.normal(size=400)
    got = prcc(X, y)
    R = stats.rankdata(np.column_stack([X, y]), axis=0)
    for j in range(3):
        others = np.column_stack([np.ones(400), np.delete(R[:, :3], j, axis=1)])
        rx = R[:, j] - others @ np.linalg.lstsq(others, R[:, j], rcond=None)[0]
        ry = R[:, 3] - others @ np.linalg.lstsq(others, R[:, 3], rcond=None)[0]
        assert got[j] == pytest.approx(np.corrcoef(rx, ry)[0, 1], abs=1e-10)


@pytest.fixture(scope="module")
def fake(tmp_path_factory):
    return make_fake_campaign(
        tmp_path_factory.mktemp("sens") / "c", 600, histories=False, violate={"failed": [1, 2, 3]}
    )


def test_sensitivity_on_campaign(fake):
    res = sensitivity(fake["path"], n_boot=100, given=False)
    assert "E_Pa" in res.dropped_constant and "E_Pa" not in res.inputs
    assert res.outputs == ["omega_final", "alpha_max_deg", "side_spread", "tension_min_after_deploy_N"]
    assert res.n_used["omega_final"] == 597  # failed runs have no outputs
    assert res.ranking("omega_final")[0] == "omega0_radps_3"
    assert set(res.ranking("alpha_max_deg")[:3]) == {"dD_over_D_1", "dD_over_D_2", "dD_over_D_3"}
    t = res.tables["omega_final"]
    assert ((t["spearman_lo"] <= t["spearman"] + 1e-12) & (t["spearman"] <= t["spearman_hi"] + 1e-12)).all()
    assert ((t["prcc_lo"] <= t["prcc"] + 1e-12) & (t["prcc"] <= t["prcc_hi"] + 1e-12)).all()
    top = t.iloc[0]
    assert top["spearman_lo"] > 0.8 and top["prcc_lo"] > 0.9
    # an input with no effect has a CI covering 0
    m = t[t["input"] == "m_e_kg"].iloc[0]
    assert m["spearman_lo"] < 0 < m["spearman_hi"]
    assert res.sobol == {}  # not a Saltelli design
    json.loads(res.to_json())


def test_sobol_ishigami_via_salib(tmp_path):
    info = make_saltelli_campaign(tmp_path / "s", 2048, calc_second_order=True)
    res = sensitivity(info["path"], ["omega_final"], n_boot=20, given=False)
    S1, ST = ishigami_indices()
    tab = res.sobol["omega_final"].set_index("input").loc[["x_1", "x_2", "x_3"]]
    np.testing.assert_allclose(tab["S1"], S1, atol=0.05)
    np.testing.assert_allclose(tab["ST"], ST, atol=0.05)
    assert "E_Pa" in res.dropped_constant
    # first-order only design (N(D+2) rows)
    info = make_saltelli_campaign(tmp_path / "s1", 2048, calc_second_order=False)
    res = sensitivity(info["path"], ["omega_final"], n_boot=20, given=False)
    tab = res.sobol["omega_final"].set_index("input").loc[["x_1", "x_2", "x_3"]]
    np.testing.assert_allclose(tab["S1"], S1, atol=0.06)
    np.testing.assert_allclose(tab["ST"], ST, atol=0.06)


def test_sobol_skipped_with_failed_runs(tmp_path):
    import pyarrow.parquet as pq

    info = make_saltelli_campaign(tmp_path / "s", 256)
    f = tmp_path / "s" / "summary" / "part-00000.parquet"
    df = pq.read_table(f).to_pandas()
    df.loc[5, "status"] = 2
    df.to_parquet(f, index=False)
    restamp(info["path"])  # the edit is on purpose: record its checksum
    res = sensitivity(info["path"], ["omega_final"], n_boot=10, given=False)
    assert res.sobol == {} and any("failed" in n for n in res.notes)


def test_cli_sensitivity(fake, capsys, tmp_path):
    assert (
        report_main(
            ["sensitivity", str(fake["path"]), "--outputs", "omega_final", "--n-boot", "30", "--no-given", "--json"]
        )
        == 0
    )
    js = json.loads(capsys.readouterr().out)
    assert js["correlations"]["omega_final"][0]["input"] == "omega0_radps_3"
    assert report_main(["sensitivity", str(fake["path"]), "--n-boot", "10", "--given-boot", "10"]) == 0
    assert "omega0_radps_3" in capsys.readouterr().out
    assert report_main(["sensitivity", str(fake["path"]), "--outputs", "nope"]) == 2
    assert "nope" in capsys.readouterr().err
    assert report_main(["sensitivity", str(tmp_path / "missing")]) == 2
    with pytest.raises(McError):
        sensitivity(tmp_path / "missing")


def test_batched_bootstrap_equals_one_resample_at_a_time():
    from mc.analysis.correlations import _boot_block, _corr_with_last, _prcc_from_ranks, _ranks

    rng = np.random.default_rng(3)
    X = rng.normal(size=(300, 4))
    y = X[:, 0] + 0.3 * X[:, 1] ** 2 + np.round(rng.normal(size=300))  # ties in y
    A = np.column_stack([X, y])
    idx = rng.integers(0, 300, (7, 300))
    sp, pr = _boot_block(A, _ranks(A), idx)
    for b in range(7):
        R = _ranks(A[idx[b]])
        np.testing.assert_allclose(sp[b], _corr_with_last(R), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(pr[b], _prcc_from_ranks(R), rtol=1e-8, atol=1e-10)


def test_one_default_resample_count():
    from mc.analysis.sensitivity import DEFAULT_N_BOOT
    from mc.cli import report as cli_report
    from mc.paths import read_toml

    root = Path(__file__).resolve().parents[2]
    assert cli_report.DEFAULT_N_BOOT == DEFAULT_N_BOOT
    from mc.analysis.gsa import GIVEN_DATA_BOOT

    assert cli_report.GIVEN_DATA_BOOT == GIVEN_DATA_BOOT
    assert (
        read_toml(root / "pipelines" / "dispersion.toml", "pipeline", ValueError)["report"]["n_boot"] == DEFAULT_N_BOOT
    )


def test_variance_concentration_of_a_normal_sample():
    """The top 1 % of a normal sample carry 2 (q phi(q) + 1 - Phi(q)) of its variance, q = Phi^-1(0.995)."""
    from mc.analysis.gsa import variance_concentration

    q = stats.norm.ppf(0.995)
    exact = 2 * (q * stats.norm.pdf(q) + stats.norm.sf(q))  # 0.0845
    y = np.random.default_rng(5).normal(size=400_000)
    assert variance_concentration(y) == pytest.approx(exact, abs=0.003)
    y[:3] = 1e4  # three runs of another regime
    assert variance_concentration(y) > 0.99


def test_sobol_honesty_check(tmp_path):
    """Ishigami at N=2048: trusted, no flag; with 0.2 % of the runs' outputs multiplied by 1000 (a planted
    rare regime) the same design is flagged, loudly, in the table, the text and the JSON."""
    import pyarrow.parquet as pq

    from mc.analysis.sensitivity import format_sensitivity

    info = make_saltelli_campaign(tmp_path / "s", 2048, calc_second_order=False)
    res = sensitivity(info["path"], ["omega_final"], n_boot=0, given=False)
    chk, tab = res.sobol_check["omega_final"], res.sobol["omega_final"]
    assert chk["status"] == "trusted" and chk["flags"] == [] and (tab["flag"] == "").all(), tab
    assert chk["max_half_width"] < 0.1 and 0.05 < chk["concentration"] < 0.2
    f = tmp_path / "s" / "summary" / "part-00000.parquet"
    df = pq.read_table(f).to_pandas()
    bad = np.random.default_rng(0).choice(len(df), int(0.002 * len(df)), replace=False)
    df.loc[bad, "omega_final"] *= 1000.0
    df.to_parquet(f, index=False)
    restamp(info["path"])  # the edit is on purpose: record its checksum
    res = sensitivity(info["path"], ["omega_final"], n_boot=0, given=False)
    chk = res.sobol_check["omega_final"]
    assert chk["status"] == "flagged" and chk["concentration"] > 0.5 and chk["n_needed"] is None
    assert "FLAGGED" in format_sensitivity(res)
    assert json.loads(res.to_json())["sobol_check"]["omega_final"]["status"] == "flagged"


def test_sobol_flags_an_index_outside_its_range():
    from mc.analysis.gsa import base_samples_for, sobol_checked
    from SALib.sample import sobol as sobol_sample

    problem = {"num_vars": 3, "names": ["a", "b", "c"], "bounds": [[0, 1]] * 3}
    X = sobol_sample.sample(problem, 64, calc_second_order=False, seed=2)
    y = X[:, 0] + 1e-3 * X[:, 1]
    y[7] = 1e6  # one run owns the variance
    tab, chk = sobol_checked(problem, y, second_order=False, num_resamples=50)
    assert chk["status"] == "flagged" and tab["flag"].str.len().gt(0).any()
    assert base_samples_for(64, 0.2) == 256 and base_samples_for(64, 0.05) == 64


def test_given_data_indices_on_ishigami():
    """OpenTURNS rank-Sobol S1 from an iid sample covers Ishigami's exact S1 within its interval; PAWN
    ranks x_2 > x_1 > x_3 (no closed form)."""
    from tests.helpers.fake_campaign import ishigami
    from mc.analysis.gsa import given_data_indices

    X = np.random.default_rng(11).uniform(-math.pi, math.pi, (3000, 3))
    t = given_data_indices(X, ishigami(X), ["x_1", "x_2", "x_3"], n_boot=50).set_index("input")
    S1, _ = ishigami_indices()
    for j, name in enumerate(["x_1", "x_2", "x_3"]):
        assert t.loc[name, "S1_lo"] <= S1[j] <= t.loc[name, "S1_hi"], t
    assert list(t["pawn"].sort_values(ascending=False).index) == ["x_2", "x_1", "x_3"]


def test_given_data_on_a_random_campaign(fake):
    res = sensitivity(fake["path"], ["omega_final"], n_boot=0, given_boot=20)
    g = res.given["omega_final"]
    assert set(g) == {"all completed", "clean"} and g["all completed"]["n"] == 597
    assert g["clean"]["table"].iloc[0]["input"] == "omega0_radps_3"
    js = json.loads(res.to_json())["given_data"]["omega_final"]
    assert js["clean"]["table"][0]["input"] == "omega0_radps_3" and "stick-slip" in res.regime_rule


def test_share_text_keeps_rare_events():
    from mc.analysis.gsa import share_text

    assert share_text(18, 5000) == "0.36 %" and share_text(0, 5000) == "0 %" and share_text(3, 2048) == "0.15 %"
    assert share_text(1495, 1500) == "100 %" and share_text(50, 1000) == "5 %"


def test_filtering_finds_the_inputs_of_a_planted_failure_region():
    """Failures where x_0 + 0.5 x_1 > 1.3 (about 2.5 % of 4000 uniform runs): x_0 and x_1 lead, significant
    after Bonferroni; an event independent of the inputs gives nothing significant."""
    from mc.analysis.gsa import failure_drivers

    rng = np.random.default_rng(2)
    X = rng.uniform(size=(4000, 8))
    names = [f"x{j}" for j in range(8)]
    ev = X[:, 0] + 0.5 * X[:, 1] > 1.3
    fd = failure_drivers(X, names, {"planted": ev, "coin": rng.uniform(size=4000) < 0.01, "rare": ev & (X[:, 0] > 2)})
    t = fd["planted"]["table"]
    assert list(t["input"][:2]) == ["x0", "x1"] and t["significant"].tolist() == [True, True] + [False] * 6
    assert (t["ks_lo"][:2] <= t["ks"][:2]).all() and (t["ks"][:2] <= t["ks_hi"][:2]).all()
    assert fd["planted"]["n_event"] == int(ev.sum()) and "%" in fd["planted"]["target"]
    assert not fd["coin"]["table"]["significant"].any()
    assert fd["rare"]["table"] is None and "fewer than" in fd["rare"]["note"]


def test_cli_failure_drivers(fake, capsys):
    assert report_main(["sensitivity", str(fake["path"]), "--n-boot", "10", "--no-given", "--json"]) == 0
    js = json.loads(capsys.readouterr().out)
    fd = js["failure_drivers"]
    assert any(k.startswith("any criterion") for k in fd) and all("n_event" in v for v in fd.values())
    assert fd["g (limit state) (margin)"]["kind"] == "margin tail"  # cert's limit state as a continuous target


def test_failure_drivers_note_when_a_column_is_missing(tmp_path):
    """A campaign without a column the requirements read (an older dataset): one note, no traceback."""
    from mc.analysis.requirements import default_requirements_path

    info = make_saltelli_campaign(tmp_path / "s", 64, calc_second_order=False)
    res = sensitivity(info["path"], ["omega_final"], n_boot=0, given=False, requirements=default_requirements_path())
    assert res.failure == {} and any(n.startswith("failure drivers not computed") for n in res.notes)


def test_given_data_tables_are_the_same_in_worker_processes(monkeypatch):
    """The given-data tables computed in worker processes (large campaigns) equal those computed in this
    one, value for value: each call seeds OpenTURNS's and SALib's generators itself."""
    from tests.helpers.fake_campaign import ishigami
    from mc.analysis import gsa as sens_mod

    rng = np.random.default_rng(3)
    data = [(X, ishigami(X) + k) for k, X in enumerate(rng.uniform(-math.pi, math.pi, (2, 400, 3)))]
    kw = dict(confidence=0.9, n_boot=10, seed=4)
    monkeypatch.setattr(sens_mod, "GIVEN_PARALLEL_MIN", 10**12)
    here = sens_mod._given_tables(data, ["x_1", "x_2", "x_3"], **kw)
    monkeypatch.setattr(sens_mod, "GIVEN_PARALLEL_MIN", 0)
    monkeypatch.setattr("os.cpu_count", lambda: 2)
    there = sens_mod._given_tables(data, ["x_1", "x_2", "x_3"], **kw)
    for a, b in zip(here, there, strict=True):
        assert a.equals(b), (a, b)
