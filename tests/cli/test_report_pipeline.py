"""Pipelines run -> report -> check: the exit code is the check's; a broken stage gives 2."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

from mc.errors import McError
from mc.cli import main as report_main
from mc.cli.pipeline import load_pipeline, mc_command, pipeline_level, run_pipeline

ROOT = Path(__file__).resolve().parents[2]
FAKE = str(ROOT / "tests" / "helpers" / "fake_campaign.py")
REQ = str(ROOT / "pipelines" / "requirements.toml")


def _pipe(tmp_path, n=60, rate=0.2, stages='["run", "check"]', command=None, req=REQ):
    command = command or f'["{sys.executable}", "{FAKE}", "{{out}}", "-n", "{{n}}", "--n-t", "11"]'
    p = tmp_path / "p.toml"
    p.write_text(f'''name = "t"
stages = {stages}
[run]
spec = "unused.toml"
n = {n}
seed = 1
out = "{tmp_path}/runs/{{name}}"
command = {command}
[report]
campaign = "{tmp_path}/runs/{{name}}"
out = "{tmp_path}/reports/{{name}}"
requirements = "{req}"
n_boot = 10
[check]
campaign = "{tmp_path}/runs/{{name}}"
requirements = "{req}"
max_failure_rate = {rate}
json = "{tmp_path}/check.json"
''')
    return p


def test_shipped_pipelines_parse():
    d = load_pipeline(ROOT / "pipelines" / "dispersion.toml")
    assert d["stages"] == ["run", "fidelity", "report", "check"]
    assert (d["fidelity"]["enabled"], d["fidelity"]["set"], d["fidelity"]["passing"]) == (
        False,
        {"tether_nodes": 8},
        200,
    )
    assert d["run"]["out"] == str(ROOT / "runs" / "default") and (d["check"]["success"], d["check"]["confidence"]) == (
        0.9973,
        0.90,
    )
    assert pipeline_level(d) == pytest.approx((1 - 0.9973, 0.90), rel=1e-12)
    assert d["run"]["base"] == "damped_tether"  # the shipped design, docs/MODEL.md D22
    assert d["run"]["n"] >= 852  # enough runs to claim 99.73 % at 90 % with zero failures
    ci = load_pipeline(ROOT / "pipelines" / "ci.toml", ["run.n=20", "check.confidence=0.9"])
    assert ci["run"]["n"] == 20 and ci["check"]["confidence"] == 0.9
    # the gate checks the field's 99.73 % at 90 % (issue 31), with the measurement in the file
    assert not ci["check"].get("placeholder") and pipeline_level(ci)[0] == pytest.approx(0.0027, rel=1e-12)
    assert "Measured" in (ROOT / "pipelines" / "ci.toml").read_text()
    assert mc_command()


def test_pipeline_pass_and_fail(tmp_path):
    # the fake writer plants 4 bad runs out of 60: upper bound ~ 15 %
    assert run_pipeline(_pipe(tmp_path, rate=0.3)) == 0
    assert (tmp_path / "check.json").is_file()
    assert run_pipeline(_pipe(tmp_path, rate=0.05)) == 1
    assert run_pipeline(_pipe(tmp_path), {"check.max_failure_rate": 0.3}) == 0


def test_pipeline_with_report(tmp_path):
    assert run_pipeline(_pipe(tmp_path, n=30, rate=0.5, stages='["run", "report", "check"]')) == 0
    assert (tmp_path / "reports" / "t" / "index.html").is_file()


def _fidelity_pipe(tmp_path, enabled="false"):
    p = _pipe(tmp_path, n=12, rate=0.9, stages='["run", "fidelity", "check"]')
    p.write_text(
        p.read_text()
        + f'''[fidelity]
enabled = {enabled}
campaign = "{tmp_path}/runs/{{name}}"
set = {{rtol = 1e-8}}
passing = 1
'''
    )
    return p


def test_fidelity_stage_off_by_default(tmp_path, caplog):
    """[fidelity] between run and check: skipped when disabled; its keys parsed and checked before any stage."""
    p = _fidelity_pipe(tmp_path)
    caplog.set_level("INFO", logger="mc")
    assert run_pipeline(p) == 0 and "fidelity: skipped" in caplog.text
    assert not (tmp_path / "runs" / "t" / "fidelity.json").exists()
    cfg = load_pipeline(p, ["fidelity.set.tether_damping_Ns=2", "fidelity.passing=5"])
    assert cfg["fidelity"]["set"] == {"rtol": 1e-8, "tether_damping_Ns": 2} and cfg["fidelity"]["passing"] == 5
    with pytest.raises(McError, match="fidelity.passing: must be >= 0"):
        load_pipeline(p, ["fidelity.passing=-1"])
    p.write_text(p.read_text().replace('stages = ["run", "fidelity", "check"]', 'stages = ["run", "check"]'))
    p.write_text(p.read_text().replace("enabled = false", "enabled = true"))
    with pytest.raises(McError, match="'fidelity' is not in stages"):
        load_pipeline(p)


@pytest.mark.slow
def test_fidelity_stage_runs_when_enabled(tmp_path):
    """Enabled, mc fidelity re-flies the campaign's failing runs and a sample of the passing ones (the real
    simulator; rtol replaced, a field every model has) before the check, which then reports it (~30 s)."""
    p = _fidelity_pipe(tmp_path, enabled="true")
    assert run_pipeline(p, ["fidelity.set.rtol=1e-9"]) == 0
    meta = json.loads((tmp_path / "runs" / "t" / "fidelity.json").read_text())
    assert meta["sets"] == {"rtol": 1e-9} and len(meta["strata"]["passing"]) == 1
    assert json.loads((tmp_path / "check.json").read_text())["fidelity"]["table"]


def test_broken_stages_never_pass(tmp_path):
    # run fails -> 2 even though the check would pass
    p = _pipe(tmp_path, rate=0.9, command=f'["{sys.executable}", "-c", "import sys; sys.exit(3)"]')
    assert run_pipeline(p) == 2
    # run succeeds but writes nothing -> 2
    p = _pipe(tmp_path, rate=0.9, command=f'["{sys.executable}", "-c", "pass"]')
    assert run_pipeline(p) == 2
    # bad requirements -> 2
    bad = tmp_path / "bad.toml"
    bad.write_text('[[check]]\nname="x"\n')
    assert run_pipeline(_pipe(tmp_path, rate=0.9, req=str(bad))) == 2
    # missing command -> 2
    p = _pipe(tmp_path, rate=0.9, command='["/nonexistent/mc"]')
    assert run_pipeline(p) == 2


def test_pipeline_file_errors(tmp_path, capsys):
    with pytest.raises(McError, match="not found"):
        load_pipeline(tmp_path / "none.toml")
    p = tmp_path / "p.toml"
    p.write_text(
        'stages = ["run", "check"]\n[run]\nspec="s"\nn=1\nout="o"\nbogus=1\n[check]\ncampaign="c"\n'
        "max_failure_rate=0.01\n"
    )
    with pytest.raises(McError, match=r"p\.toml: run\.bogus: unknown key"):
        load_pipeline(p)
    p.write_text('stages = ["check", "run"]\n')
    with pytest.raises(McError, match="last stage"):
        load_pipeline(p)
    p.write_text(
        '[check]\ncampaign="c"\nmax_failure_rate=2\n[run]\nspec="s"\nn=1\nout="o"\n[report]\ncampaign="c"\nout="o"\n'
    )
    with pytest.raises(McError, match=r"check\.max_failure_rate: must be in \(0, 1\)"):
        load_pipeline(p)
    assert report_main(["pipeline", str(p)]) == 2
    assert "max_failure_rate" in capsys.readouterr().err
    with pytest.raises(McError, match="unknown stage"):
        load_pipeline(ROOT / "pipelines" / "ci.toml", ["nope.n=3"])
