"""One path rule (issue 26): a relative path inside a file is relative to that file's folder; one on the
command line is relative to the current folder; errors name the resolved path.

Every file kind with path keys is covered: case (``base``), spec (``base``), sweep (``dispersions``,
``base``, ``requirements``) and pipeline (:data:`mc.cli.pipeline.PATH_KEYS`).  Requirements files hold
no paths.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mc.cli.pipeline import PATH_KEYS, load_pipeline
from mc.errors import InputError
from mc.model.case import CaseError, load_case

ROOT = Path(__file__).resolve().parents[2]
SPEC = '[params]\nmasses_kg = { dist = "normal", mean = 10.0, sigma = 0.2, truncate_sigma = 4 }\n'


@pytest.fixture()
def mission(tmp_path, monkeypatch):
    """tmp/mine/{x,y}.toml cases, tmp/mine/spec.toml; the current folder is tmp (not mine/)."""
    d = tmp_path / "mine"
    d.mkdir()
    (d / "x.toml").write_text('base = "deployable"\nname = "x"\nL_d_m = 300.0\n')
    (d / "y.toml").write_text('base = "x.toml"\nname = "y"\n')  # relative to mine/, not to the cwd
    (d / "spec.toml").write_text('base = "x.toml"\n' + SPEC)
    monkeypatch.chdir(tmp_path)
    return d


def test_case_base_is_relative_to_the_case_file(mission):
    assert load_case("mine/y.toml").L_d_m == 300.0
    (mission / "z.toml").write_text('base = "nothere.toml"\n')
    with pytest.raises(CaseError, match=r"mine/z.toml: base: mine/nothere.toml: file not found"):
        load_case("mine/z.toml")


def test_spec_base_in_the_file_is_relative_to_it_and_cli_base_to_the_cwd(mission):
    from mc.campaign.spec import load_spec

    assert load_spec("mine/spec.toml").base.L_d_m == 300.0
    # mc run mine/spec.toml --base mine/x.toml: the option is relative to the current folder (issue 26:
    # it was resolved against the spec's folder, giving mine/mine/x.toml: file not found)
    assert load_spec("mine/spec.toml", base="mine/x.toml").base.L_d_m == 300.0
    with pytest.raises(InputError, match=r"base: .*mine/gone.toml: file not found") as e:
        load_spec("mine/spec.toml", base="mine/gone.toml")
    assert "mine/mine" not in str(e.value)


def test_mc_run_base_on_the_command_line(mission, capsys):
    from mc.cli import main

    rc = main(["run", "mine/spec.toml", "-n", "2", "--out", "o", "--base", "mine/nothere.toml"])
    err = capsys.readouterr().err
    assert rc == 2 and "mine/nothere.toml: file not found" in err and "mine/mine" not in err
    assert not Path("o").exists()


def test_sweep_paths_are_relative_to_the_sweep_file(mission):
    from mc.campaign.sweep_run import load_sweep

    req = mission / "req.toml"
    req.write_text((ROOT / "pipelines" / "requirements.toml").read_text())
    (mission / "s.toml").write_text(
        'dispersions = "spec.toml"\nbase = "x.toml"\nn = 2\nrequirements = "req.toml"\nmax_failure_rate = 0.1\n'
        '[design]\nkind = "grid"\n[design.params.T_min_N]\nvalues = [0.3]\n'
    )
    sw = load_sweep("mine/s.toml")
    assert Path(sw.spec_path).resolve() == (mission / "spec.toml").resolve()
    assert Path(sw.requirements_path).resolve() == req.resolve()
    assert sw.points[0].case.L_d_m == 300.0


def _all_path_pipeline(folder: Path) -> Path:
    lines = ['name = "p"', 'stages = ["run", "report", "check"]']
    for st, keys in PATH_KEYS.items():
        if st == "sweep":
            continue
        lines.append(f"[{st}]")
        lines += [f'{k} = "{st}_{k}.toml"' for k in keys]
        if st == "run":
            lines += ["n = 2"]
        if st == "check":
            lines += ["max_failure_rate = 0.1"]
    p = folder / "pipeline.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_every_pipeline_path_key_is_relative_to_the_file(mission):
    cfg = load_pipeline(Path("mine") / _all_path_pipeline(mission).name)
    for st, keys in PATH_KEYS.items():
        if st == "sweep":
            continue
        for k in keys:
            assert cfg[st][k] == os.path.join("mine", f"{st}_{k}.toml"), (st, k)
    (mission / "sw.toml").write_text(
        'name = "s"\nstages = ["sweep"]\n[sweep]\nsweep = "a.toml"\nout = "o"\nreport = "r"\n'
    )
    sw = load_pipeline("mine/sw.toml")["sweep"]
    assert (sw["sweep"], sw["out"], sw["report"]) == ("mine/a.toml", "mine/o", "mine/r")


def test_pipeline_set_values_are_relative_to_the_cwd_and_names_stay_names(mission):
    p = _all_path_pipeline(mission)
    cfg = load_pipeline(p, ['run.spec="other/spec.toml"', 'run.base="nominal"', 'check.json="c.json"'])
    assert cfg["run"]["spec"] == "other/spec.toml" and cfg["check"]["json"] == "c.json"
    assert cfg["run"]["base"] == "nominal"  # a built-in case name is no path
    assert load_pipeline(p, ['run.base="x.toml"'])["run"]["base"] == "x.toml"  # given: as given


def test_shipped_pipelines_resolve_from_anywhere(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in ("dispersion", "ci"):
        cfg = load_pipeline(ROOT / "pipelines" / f"{name}.toml")
        assert Path(cfg["run"]["spec"]).is_file() and Path(cfg["check"]["requirements"]).is_file()
        assert Path(cfg["run"]["out"]).parent == ROOT / "runs"
