"""Design sweeps (mc sweep): common random numbers, per-point programs, recovery of a known failure
curve by the sweep report's statistics, resume after SIGKILL, and the one-line error contract."""

import json
import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mc.analysis.sweep_report import analyse_sweep, make_sweep_report
from mc.campaign.dataset_store import read_summary
from mc.campaign.execute import CampaignError
from mc.campaign.fake import FakeRunner
from mc.campaign.sampling import sample, unit_design
from mc.campaign.sweep_run import SweepError, load_sweep, parse_sweep, point_spec, run_sweep
from mc.cli import main

ROOT = Path(__file__).resolve().parents[2]

SPEC = """
base = "nominal"
design = "random"
seed = 3
[params]
v_sep_mps = { dist = "uniform", low = 0.0, high = 1.0 }
masses_kg = { dist = "normal", sigma_rel = 0.01, truncate_sigma = 3 }
m_e_kg = { dist = "normal", sigma_rel = 0.10, truncate_sigma = 3 }
"""
REQ = """
[parameters]
omega_nominal = 1.0
[[check]]
name = "formed"
column = "formed"
op = "=="
value = true
reason = "the triangle must form"
[[check]]
name = "final_spin"
column = "omega_final"
op = "within_rel"
value = "omega_nominal"
tol = 10.0
reason = "spin near the point's own nominal"
"""
T_VALUES = [0.05, 0.2, 0.4, 0.6, 0.8]


def _write(tmp_path, n=200, values=T_VALUES, extra="", param="T_min_N"):
    (tmp_path / "spec.toml").write_text(SPEC)
    (tmp_path / "req.toml").write_text(REQ)
    (tmp_path / "sw.toml").write_text(
        textwrap.dedent(f"""
        dispersions = "spec.toml"
        n = {n}
        requirements = "req.toml"
        max_failure_rate = 0.3
        confidence = 0.99
        follow_nominal = {{ omega_nominal = "omega_final" }}
        chunk_size = 10
        {extra}
        [design]
        kind = "grid"
        [design.params.{param}]
        values = {values!r}
        """)
    )
    return tmp_path / "sw.toml"


# A fake "nominal program": its spin depends on T_min so that follow_nominal is visible.
def _fake_nominal(case):
    return {"omega_final": 0.015 * (1.0 - case.T_min_N / 10.0)}


FAKE = FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"))  # P(not formed | T_min = x) = x exactly


def test_crn_dispersion_draws_bit_identical_across_points():
    sw = load_sweep(ROOT / "sweeps" / "tension_floor.toml")
    specs = [point_spec(sw, p) for p in sw.points]
    assert len({s.identity() for s in specs}) == len(specs)  # distinct campaigns ...
    assert [s.base.T_min_N for s in specs] == [0.01, 0.05, 0.1, 0.17, 0.2, 0.3]  # 0.4 N does not deploy
    U0 = unit_design(specs[0], sw.seed, 12, sw.dispersion_design)
    S0 = sample(specs[0], sw.seed, 12, sw.dispersion_design)
    for s in specs[1:]:  # ... drawing the same scatter
        assert unit_design(s, sw.seed, 12, sw.dispersion_design).tobytes() == U0.tobytes()
        S = sample(s, sw.seed, 12, sw.dispersion_design)
        assert list(S.columns) == list(S0.columns)
        for c in S0.columns:
            assert S[c].to_numpy().tobytes() == S0[c].to_numpy().tobytes(), c


def test_crn_dispersed_design_parameter_keeps_its_unit_draws(tmp_path):
    """m_e is dispersed 10 % around the point's value: same unit draws, values scale with the point."""
    sw = load_sweep(_write(tmp_path, n=8, values=[0.1, 0.4], param="m_e_kg"))
    a, b = (sample(point_spec(sw, p), sw.seed, 8, sw.dispersion_design) for p in sw.points)
    np.testing.assert_allclose(b["m_e_kg"] / a["m_e_kg"], 4.0, rtol=1e-13)
    for c in a.columns:
        if c != "m_e_kg":
            assert a[c].to_numpy().tobytes() == b[c].to_numpy().tobytes(), c


def test_each_point_flies_its_own_nominal_program():
    """Program-only T_min reaches each point's program: docs/MODEL.md D9 gives 0.01504 1/s (relative)
    at T_min = 0.01 N and 0.01382 at 0.2 N."""
    from mc.campaign.sweep_run import _nominal_summary

    sw = load_sweep(ROOT / "sweeps" / "tension_floor.toml")
    by_t = {p.case.T_min_N: p.case for p in sw.points}
    assert _nominal_summary(by_t[0.01])["omega_final_rel"] == pytest.approx(0.01504, abs=1e-5)
    assert _nominal_summary(by_t[0.2])["omega_final_rel"] == pytest.approx(0.01382, abs=1e-5)


def test_fake_sweep_recovers_the_known_failure_curve(tmp_path):
    sw = load_sweep(_write(tmp_path))
    out = tmp_path / "out"
    m = run_sweep(sw, out, runner=FAKE, nominal=_fake_nominal, progress="none")
    assert m["status"] == "complete" and [p["counts"]["done"] for p in m["points"]] == [200] * 5
    # every point stores the same dispersion inputs (common random numbers, in the dataset itself)
    frames = [read_summary(out / p["dir"]) for p in m["points"]]
    for f in frames[1:]:
        for c in ("run_id", "v_sep_mps", "masses_kg_1", "m_e_kg"):
            assert f[c].to_numpy().tobytes() == frames[0][c].to_numpy().tobytes()
    an = analyse_sweep(out)
    pts = an.points.set_index("T_min_N")
    for x in T_VALUES:
        r = pts.loc[x]
        assert r["n"] == 200 and r["lo_overall"] <= x <= r["hi_overall"], (x, r["lo_overall"], r["hi_overall"])
        assert r["k_overall"] == r["k_formed"] and r["k_final_spin"] == 0
        assert r["nominal_omega_final"] == pytest.approx(0.015 * (1 - x / 10))
    # verdicts against the allowed 0.3 at 99 %: clear passes and clear failures
    assert pts.loc[0.05, "verdict"] == "PASS" and pts.loc[0.8, "verdict"] == "FAIL"
    assert pts.loc[0.6, "verdict"] == "FAIL"
    # paired differences: the true difference b - a lies in each interval, and the nested failures
    # (same draw, higher threshold) make CRN beat independent draws
    fo = an.paired[an.paired["output"] == "fail_overall"]
    assert len(fo) == 4
    for _, r in fo.iterrows():
        true = pts.index[list(pts["index"]).index(r["b"])] - pts.index[list(pts["index"]).index(r["a"])]
        assert r["ci_low"] <= true <= r["ci_high"]
        assert 0.0 < r["variance_ratio"] < 1.0
        assert r["ci_high"] - r["ci_low"] < 2 * r["half_width_independent"]
    html = make_sweep_report(out, tmp_path / "rep")
    text = html.read_text()
    assert "Recommended region" in text and "T_min_N=0.05" in text
    for png in ("failure_T_min_N.png", "stickslip_T_min_N.png", "percentiles_T_min_N.png", "paired_T_min_N.png"):
        assert (tmp_path / "rep" / png).stat().st_size > 1000
    summ = json.loads((tmp_path / "rep" / "sweep_summary.json").read_text())
    assert "T_min_N=0.05" in summ["recommended"] and "T_min_N=0.8" not in summ["recommended"]


def test_resume_is_refused_for_a_changed_sweep(tmp_path):
    sw = load_sweep(_write(tmp_path, n=10, values=[0.1, 0.5]))
    run_sweep(sw, tmp_path / "out", runner=FAKE, nominal=_fake_nominal, progress="none")
    sw2 = load_sweep(_write(tmp_path, n=10, values=[0.1, 0.6]))
    with pytest.raises(CampaignError) as e:
        run_sweep(sw2, tmp_path / "out", runner=FAKE, nominal=_fake_nominal, progress="none")
    assert "differs" in str(e.value)


@pytest.mark.parametrize(
    "extra, design, needle",
    [
        ("bogus = 1", None, "bogus"),
        ("", '[design]\nkind = "grid"\n[design.params.masses_kgz]\nvalues = [1]', "masses_kgz"),
        ("", '[design]\nkind = "grid"\n[design.params.v_sep_mps]\nvalues = [0.1]', "v_sep_mps"),  # spec sets it
        ("", '[design]\nkind = "grid"\n[design.params.T_min_N]\nvalues = [-1.0]', "T_min_N"),
        ("", '[design]\nkind = "lhs"\nn_points = 1\n[design.params.T_min_N]\nlow = 0.0\nhigh = 1.0', "n_points"),
    ],
)
def test_bad_sweep_files_name_the_key(tmp_path, extra, design, needle):
    (tmp_path / "spec.toml").write_text(SPEC)
    d = design or "[design]\n[design.params.T_min_N]\nvalues = [0.1]"
    (tmp_path / "sw.toml").write_text(f'dispersions = "spec.toml"\nn = 4\n{extra}\n{d}\n')
    with pytest.raises(SweepError) as e:
        load_sweep(tmp_path / "sw.toml")
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_program_parameter_with_program_case_base_is_refused(tmp_path):
    (tmp_path / "spec.toml").write_text(
        'base = "paper_perturbed"\n[params]\nm_e_kg = { dist = "normal", sigma_rel = 0.1, truncate_sigma = 3 }\n'
    )
    (tmp_path / "sw.toml").write_text(
        'dispersions = "spec.toml"\nn = 4\n[design]\n[design.params.T_min_N]\nvalues = [0.1, 0.2]\n'
    )
    with pytest.raises(SweepError, match="program_case"):
        load_sweep(tmp_path / "sw.toml")


def test_lhs_design_over_a_range(tmp_path):
    (tmp_path / "spec.toml").write_text(SPEC)
    sw = parse_sweep(
        'dispersions = "spec.toml"\nn = 4\n[design]\nkind = "lhs"\nn_points = 6\nseed = 2\n'
        "[design.params.T_min_N]\nlow = 0.01\nhigh = 0.4\nlog = true\n"
        "[design.params.p_kgps2]\nlow = 0.1\nhigh = 0.2\n",
        str(tmp_path / "sw.toml"),
    )
    t = sorted(p.values["T_min_N"] for p in sw.points)
    assert len(t) == 6 and 0.01 <= t[0] and t[-1] <= 0.4
    # one point per stratum of log T_min
    strata = np.floor((np.log(t) - np.log(0.01)) / (np.log(0.4) - np.log(0.01)) * 6)
    assert sorted(strata) == list(range(6))


def test_cli_bad_sweep_exit_2_nothing_written(tmp_path, capsys):
    (tmp_path / "spec.toml").write_text(SPEC)
    (tmp_path / "sw.toml").write_text(
        'dispersions = "spec.toml"\nn = 0\n[design]\n[design.params.T_min_N]\nvalues = [0.1]\n'
    )
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "sw.toml"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "n:" in err and len(err.strip().splitlines()) == 1 and not out.exists()


_CHILD = """
import sys
from mc.campaign.fake import FakeRunner
from mc.campaign.sweep_run import run_sweep
from tests.campaign.test_sweep import _fake_nominal
run_sweep({sw!r}, {out!r}, runner=FakeRunner(fail_if_below=("v_sep_mps", "T_min_N"), sleep_s={sleep}),
          nominal=_fake_nominal, progress="none")
"""


def _tables(out: Path) -> list[pd.DataFrame]:
    m = json.loads((out / "sweep.json").read_text())
    return [read_summary(out / p["dir"]).drop(columns=["wall_s"]) for p in m["points"]]


@pytest.mark.slow
def test_resume_after_sigkill_equals_uninterrupted(tmp_path):
    swf = _write(tmp_path, n=40, values=[0.1, 0.3, 0.5])
    ref = tmp_path / "ref"
    run_sweep(load_sweep(swf), ref, runner=FAKE, nominal=_fake_nominal, progress="none")
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    code = _CHILD.format(sw=str(swf), out=str(out), sleep=0.02)
    proc = subprocess.Popen([sys.executable, "-c", code], env=env, start_new_session=True)
    # kill it in the middle of the second point
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (out / "points" / "p001" / "chunks").is_dir() and any((out / "points" / "p001" / "chunks").iterdir()):
            break
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    m = json.loads((out / "sweep.json").read_text())
    assert m["status"] == "running" and m["points"][2]["status"] == "pending"
    m = run_sweep(load_sweep(swf), out, runner=FAKE, nominal=_fake_nominal, progress="none")
    assert m["status"] == "complete"
    for a, b in zip(_tables(ref), _tables(out)):
        pd.testing.assert_frame_equal(a, b)
    ra, rb = analyse_sweep(ref).points, analyse_sweep(out).points
    pd.testing.assert_frame_equal(ra.drop(columns=["status"]), rb.drop(columns=["status"]))


def test_pipeline_sweep_stage_is_a_pipeline_of_its_own(tmp_path):
    from mc.cli.pipeline import load_pipeline

    cfg = load_pipeline(ROOT / "pipelines" / "tension_floor_sweep.toml")
    assert cfg["stages"] == ["sweep"] and cfg["sweep"]["out"] == str(ROOT / "runs" / "sweeps" / "tension_floor")
    bad = tmp_path / "p.toml"
    bad.write_text(
        'stages = ["sweep", "check"]\n[sweep]\nsweep = "x.toml"\nout = "o"\n'
        '[check]\ncampaign = "o"\nmax_failure_rate = 0.1\n'
    )
    with pytest.raises(Exception, match="pipeline of its own"):
        load_pipeline(bad)


@pytest.mark.slow
def test_pipeline_sweep_stage_runs_the_real_simulator(tmp_path):
    """Two points of one real run each: the stage runs mc sweep and returns the report's verdict."""
    from mc.cli.pipeline import run_pipeline

    (tmp_path / "sw.toml").write_text(
        textwrap.dedent(f"""
        dispersions = "{ROOT / "dispersions" / "default.toml"}"
        n = 1
        requirements = "{ROOT / "pipelines" / "requirements.toml"}"
        follow_nominal = {{ omega_nominal = "omega_final" }}
        max_failure_rate = 0.99
        confidence = 0.5
        [design.params.T_min_N]
        values = [0.2, 0.3]
        """)
    )
    (tmp_path / "p.toml").write_text(
        f'stages = ["sweep"]\n[sweep]\nsweep = "{tmp_path / "sw.toml"}"\nout = "{tmp_path / "out"}"\n'
    )
    rc = run_pipeline(tmp_path / "p.toml")
    summ = json.loads((tmp_path / "out" / "report" / "sweep_summary.json").read_text())
    assert rc == (0 if summ["recommended"] else 1)
    assert [p["n"] for p in summ["points"]] == [1, 1]


def test_a_point_whose_program_never_settles_reports_its_final_state():
    """T_min = 0.4 N: the nominal program stops short of L_d (468 m, docs/MODEL.md finding 2), its t99 is
    NaN; the output grid must still reach t_end (it once collapsed to t = 0, the initial state)."""
    from mc.model.case import load_case
    from mc.model.geosetup import output_grid
    from mc.model.simulate import run_case

    case = load_case("nominal").replace(T_min_N=0.4)
    t = output_grid(case, math.nan)
    assert t[0] == 0.0 and t[-1] == case.t_end_s and np.all(np.diff(t) > 0)
    s = run_case(case, history=False).summary
    assert math.isnan(s["t_settle_s"]) and not s["formed"]
    assert 460.0 < s["side_final_1"] < 475.0 and 0.01 < s["omega_final"] < 0.02


# ---- sequential points and adaptive refinement (issue 22) -------------------------------------------------
def _write_adaptive(tmp_path, refine, coarse=(0.0, 0.5, 1.0), n=40):
    (tmp_path / "spec.toml").write_text(SPEC)
    (tmp_path / "req.toml").write_text(REQ)
    (tmp_path / "sw.toml").write_text(
        textwrap.dedent(f"""
        dispersions = "spec.toml"
        n = {n}
        requirements = "req.toml"
        max_failure_rate = 0.3
        confidence = 0.95
        follow_nominal = {{ omega_nominal = "omega_final" }}
        chunk_size = 5
        until_decided = true
        [design]
        kind = "grid"
        refine = {refine}
        [design.params.T_min_N]
        values = {list(coarse)!r}
        [design.params.p_kgps2]
        values = {list(coarse)!r}
        """)
    )
    return tmp_path / "sw.toml"


def _sequential():
    from mc.cli.sweep_command import _stop_for

    return _stop_for("none")


def test_adaptive_sweep_finds_a_known_boundary_with_fewer_runs_than_the_full_grid(tmp_path):
    """A fake runner fails every run where T_min_N + p_kgps2 > 0.8 (a straight PASS/FAIL boundary off the
    grid nodes).  A 3 x 3 grid refined twice (fine spacing 0.125) with sequential points must (a) give every
    point its true verdict, (b) evaluate all four corners of every fine cell the boundary crosses (it has
    found the boundary to the fine spacing), and (c) spend fewer runs than the full 9 x 9 fine grid run
    with the same sequential test, and far fewer than the fine grid at a fixed n."""
    runner = FakeRunner(fail_above_line=("T_min_N", "p_kgps2", 0.8))
    (tmp_path / "a").mkdir()
    m = run_sweep(
        _write_adaptive(tmp_path / "a", refine=2),
        tmp_path / "a" / "out",
        runner=runner,
        nominal=_fake_nominal,
        progress="none",
        stop_for=_sequential(),
    )
    assert m["status"] == "complete"
    pts = {(round(p["values"]["T_min_N"], 9), round(p["values"]["p_kgps2"], 9)): p for p in m["points"]}
    for (x, y), p in pts.items():
        truth = "FAIL" if x + y > 0.8 else "PASS"
        assert p["sequential"]["verdict"] == truth, (x, y, p["sequential"])
    fine = [i * 0.125 for i in range(9)]
    crossing = 0
    for i in range(8):
        for j in range(8):
            corners = [(fine[i + a], fine[j + b]) for a in (0, 1) for b in (0, 1)]
            if len({x + y > 0.8 for x, y in corners}) == 2:
                crossing += 1
                for c in corners:
                    assert (round(c[0], 9), round(c[1], 9)) in pts, (c, "a corner of a crossing cell was not run")
    assert crossing >= 8
    adaptive_runs = sum(p["sequential"]["n"] for p in m["points"])
    # the full fine grid with the same sequential test
    full_file = tmp_path / "b"
    full_file.mkdir()
    (full_file / "spec.toml").write_text(SPEC)
    (full_file / "req.toml").write_text(REQ)
    text = _write_adaptive(full_file, refine=0).read_text().replace("[0.0, 0.5, 1.0]", repr(fine))
    (full_file / "sw.toml").write_text(text)
    mf = run_sweep(
        full_file / "sw.toml",
        full_file / "out",
        runner=runner,
        nominal=_fake_nominal,
        progress="none",
        stop_for=_sequential(),
    )
    full_runs = sum(p["sequential"]["n"] for p in mf["points"])
    assert len(m["points"]) < len(mf["points"]) == 81
    assert adaptive_runs < full_runs < 81 * 40
    print(
        f"adaptive: {len(m['points'])} points, {adaptive_runs} runs; full 9x9 grid: {full_runs} runs "
        f"sequential, {81 * 40} at fixed n = 40"
    )
    # the report draws the design map and uses the sequential verdicts
    an = analyse_sweep(tmp_path / "a" / "out")
    assert set(an.points["verdict_rule"]) == {"sequential"}
    rep = make_sweep_report(tmp_path / "a" / "out", tmp_path / "a" / "report")
    assert (rep.parent / "design_map.png").is_file()
    # resuming the same sweep runs nothing new and finds the same points
    m2 = run_sweep(
        tmp_path / "a" / "sw.toml",
        tmp_path / "a" / "out",
        runner=runner,
        nominal=_fake_nominal,
        progress="none",
        stop_for=_sequential(),
    )
    assert [p["values"] for p in m2["points"]] == [p["values"] for p in m["points"]]


def test_until_decided_and_refine_are_validated(tmp_path):
    tmp_path.joinpath("spec.toml").write_text(SPEC)
    tmp_path.joinpath("req.toml").write_text(REQ)
    good = _write_adaptive(tmp_path, refine=1).read_text()
    for bad, msg in [
        (good.replace("refine = 1", "refine = 9"), "design.refine"),
        (good.replace("until_decided = true", "until_decided = false"), "needs until_decided"),
        (good.replace("chunk_size = 5", 'chunk_size = 5\ndispersion_design = "lhs"'), "i.i.d."),
        (good.replace("values = [0.0, 0.5, 1.0]", "values = [0.5, 0.0, 1.0]", 1), "increasing"),
    ]:
        with pytest.raises(SweepError, match=msg):
            parse_sweep(bad, str(tmp_path / "sw.toml"))
    # mc sweep --until-decided on a file without it: the same validation
    from mc.campaign.sweep_run import sequential_sweep

    plain = good.replace("until_decided = true", "").replace("refine = 1", "refine = 0")
    sw = parse_sweep(plain, str(tmp_path / "sw.toml"))
    assert not sw.until_decided and sequential_sweep(sw).until_decided
    assert sequential_sweep(sw).identity() != sw.identity()
    lhs = parse_sweep(
        plain.replace("chunk_size = 5", 'chunk_size = 5\ndispersion_design = "lhs"'), str(tmp_path / "sw.toml")
    )
    with pytest.raises(SweepError, match="i.i.d."):
        sequential_sweep(lhs)
