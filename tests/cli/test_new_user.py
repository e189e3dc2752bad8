"""A new user's own mission, end to end (issue 26): 300 m tethers, 12/10/8 kg, spun up 20 % faster.

1. ``mc init``, edit three values (and a first-guess tension floor);
2. ``mc nominal`` fails fast where the program does not deploy (T_min = 0.5 N collapses side 2 to 4.1 m),
   passes after the fix (T_min back to the shipped 0.3 N: t99 = 515.2 s, sides within 1 m of 300 m);
3. a 50-run campaign whose requirements follow the case (the length check is against 300 m);
4. ``mc compare`` of two designs.

The quick test flies step 3 with the synthetic runner (mc.campaign.fake.SyntheticRunner) around the
mission's own case; the slow one flies the real simulator through ``mc pipeline`` (100 runs in all).
"""

from __future__ import annotations

import json
import re

import pytest

from mc.cli import main

EDITS = {
    "masses_kg": "[12.0, 10.0, 8.0]",
    "L_d_m": "300.0",
    "omega0_radps": "[0.0, 0.0, 0.12]",
}


def _edit(case_toml, **values):
    text = case_toml.read_text()
    for k, v in values.items():
        text, n = re.subn(rf"^(# )?{k} = .*$", f"{k} = {v}", text, count=1, flags=re.M)
        assert n == 1, k
    case_toml.write_text(text)


def _mission(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["init", "mine"]) == 0
    _edit(tmp_path / "mine" / "case.toml", **EDITS, T_min_N="0.5")
    capsys.readouterr()
    assert main(["nominal", "--case", "mine/case.toml"]) == 1  # fails fast, in one line
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not deploy" in err[0] and "side 2 ends at 4.1 m" in err[0]
    _edit(tmp_path / "mine" / "case.toml", T_min_N="0.3")
    assert main(["nominal", "--case", "mine/case.toml", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert all(abs(x - 300.0) <= 3.0 for x in d["l_final_m"]) and d["t99_s"] == pytest.approx(515.2, abs=0.5)
    return tmp_path / "mine", d


def test_new_user_quick(tmp_path, monkeypatch, capsys):
    from mc.campaign import run_campaign
    from mc.campaign.fake import SyntheticRunner

    mine, _ = _mission(tmp_path, monkeypatch, capsys)
    for name, extra in (("a", ""), ("b", "T_min_N = 0.25\n")):
        case = mine / f"{name}.toml"
        case.write_text(f'base = "case.toml"\nname = "{name}"\n{extra}')
        out = mine / "runs" / name  # the same spec and seed around each design: common random numbers
        run_campaign("mine/spec.toml", 50, out, seed=1, base=str(case), runner=SyntheticRunner(seed=1), progress="none")
    capsys.readouterr()
    rc = main(["check", "mine/runs/a", "--requirements", "mine/requirements.toml", "--max-failure-rate", "0.1"])
    out = capsys.readouterr().out
    assert "[297, 303] m" in out  # the length check follows the 300 m case
    assert re.search(r"^tether_length +0 +50 ", out, re.M), out
    assert rc == 0  # 0 of 50 failing: upper 95 % bound 5.8 % < 10 %
    assert main(["compare", "mine/runs/a", "mine/runs/b", "--requirements", "mine/requirements.toml"]) == 0
    out = capsys.readouterr().out
    assert "paired: common random numbers" in out and "verdict: NO WORSE" in out


@pytest.mark.slow
def test_new_user_real_simulator(tmp_path, monkeypatch, capsys):
    """The same path with the real simulator: two 50-run pipelines (the mission, and T_min = 0.25 N), compared."""
    mine, _ = _mission(tmp_path, monkeypatch, capsys)
    assert main(["pipeline", "mine/pipeline.toml", "--set", "run.n=50", "--set", "run.jobs=2"]) in (0, 1)
    check = json.loads((mine / "reports" / "mine" / "check.json").read_text())
    by = {c["name"]: c for c in check["criteria"]}
    assert "300" in by["tether_length"]["label"]
    (mine / "b.toml").write_text('base = "case.toml"\nname = "b"\nT_min_N = 0.25\n')
    rc = main(["run", "mine/spec.toml", "-n", "50", "--base", "mine/b.toml", "--out", "mine/runs/b", "--jobs", "2"])
    assert rc == 0
    capsys.readouterr()
    rc = main(["compare", "mine/runs/mine", "mine/runs/b", "--requirements", "mine/requirements.toml"])
    out = capsys.readouterr().out
    assert rc in (0, 1) and "paired: common random numbers" in out, out
