"""``mc init DIR`` (a new mission's four files) and ``mc compare A B`` (two campaigns side by side).

Quick: synthetic campaigns (mc.campaign.fake.SyntheticRunner) with planted failures; the Newcombe
interval against the published example of Newcombe (1998), Stat. Med. 17:873-890, Table II: 56/70 vs
48/80, difference 0.1833, method 10 interval [0.0524, 0.3339].
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mc.analysis.compare import cliffs_delta, compare, newcombe_interval
from mc.cli import main
from mc.cli.init import FILES
from mc.model.case import load_case, param_table

from tests.helpers.fake_campaign import make_fake_campaign  # noqa: E402


def test_init_writes_four_commented_files_that_load(tmp_path, capsys):
    d = tmp_path / "mine"
    assert main(["init", str(d)]) == 0
    assert [p.name for p in sorted(d.iterdir())] == sorted(FILES)
    text = (d / "case.toml").read_text()
    for r in param_table(load_case("deployable")):  # every field: unit, default, source
        if r["name"] == "name":
            continue
        assert f"# {r['name']}: {r['doc']} [{r['unit'] or '-'}]" in text
        assert f"source: {r['source']}" in text
    case = load_case(d / "case.toml")
    assert case.name == "mine" and case.replace(name="deployable") == load_case("deployable")
    from mc.campaign.spec import load_spec
    from mc.cli.pipeline import load_pipeline

    assert load_spec(d / "spec.toml").base.name == "mine"  # base = "case.toml", relative to the spec
    cfg = load_pipeline(d / "pipeline.toml")
    assert Path(cfg["run"]["spec"]) == d / "spec.toml" and Path(cfg["check"]["requirements"]) == d / "requirements.toml"
    assert Path(cfg["run"]["out"]) == d / "runs" / "mine"
    assert main(["init", str(d)]) == 2  # never replaces a file
    assert "exists" in capsys.readouterr().err


def test_newcombe_published_example():
    lo, hi = newcombe_interval(48, 80, 56, 70, 0.95)
    assert lo == pytest.approx(0.0524, abs=1e-4) and hi == pytest.approx(0.3339, abs=1e-4)


def test_cliffs_delta_is_the_pair_count():
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=30), rng.normal(0.5, size=25)
    brute = np.mean(np.sign(b[:, None] - a[None, :]))
    assert cliffs_delta(a, b) == pytest.approx(brute, abs=1e-12)


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    d = tmp_path_factory.mktemp("cmp")
    a = make_fake_campaign(d / "a", 120, n_t=11, violate={"spin": [3, 7]})["path"]
    same = make_fake_campaign(d / "same", 120, n_t=11, violate={"spin": [3, 7]})["path"]
    worse = make_fake_campaign(d / "worse", 120, n_t=11, violate={"spin": list(range(0, 120, 8))})["path"]
    return a, same, worse


def test_compare_gate_paired_campaigns(pair, tmp_path):
    a, same, worse = pair
    r = compare(a, worse, out_dir=tmp_path / "o")
    assert r.paired and r.rates["k_a"] == 2 and r.rates["k_b"] == 15
    assert r.rates["mcnemar"]["fail_b_only"] == 15 and r.rates["mcnemar"]["fail_a_only"] == 2
    assert r.exit_code == 1 and r.verdict.startswith("WORSE")
    lo, hi = r.rates["interval"]
    assert lo < r.rates["difference"] < hi
    assert (tmp_path / "o" / "compare_envelope_length.png").stat().st_size > 10_000
    spin = {o["output"]: o for o in r.outputs}["omega_final"]
    assert spin["paired_median_diff"] == 0.0 and spin["cliffs_delta"] < 0  # 15 runs 25 % lower in B
    ok = compare(a, same)
    assert ok.exit_code == 0 and ok.rates["difference"] == 0.0
    assert compare(a, worse, margin=0.2).exit_code == 0  # within a 20 % non-inferiority margin
    assert compare(a, same, margin=0.01).exit_code == 1  # 120 runs cannot show "within 1 %"


def test_mc_compare_cli_json_and_exit(pair, capsys, tmp_path):
    a, same, worse = pair
    assert main(["compare", str(a), str(worse), "--json", "--out", str(tmp_path / "c")]) == 1
    d = json.loads(capsys.readouterr().out)
    assert d["rates"]["k_b"] == 15 and d["paired"] is True
    assert (tmp_path / "c" / "compare.json").is_file()
    assert main(["compare", str(a), str(same)]) == 0
    out = capsys.readouterr().out
    assert "verdict: NO WORSE" in out and "Newcombe" in out
    assert main(["compare", str(a), str(tmp_path / "nope")]) == 2


def test_pipeline_check_against_a_stored_baseline(pair, tmp_path):
    from mc.cli.pipeline import run_pipeline

    a, same, worse = pair
    p = tmp_path / "ci.toml"
    for camp, rc in ((same, 0), (worse, 1)):
        p.write_text(
            f'name = "ci"\nstages = ["check"]\n[check]\ncampaign = "{camp}"\nmax_failure_rate = 0.5\nbaseline = "{a}"\n'
        )
        assert run_pipeline(p) == rc  # the verdict PASSes both times (k <= 15 of 120 vs 50 %): the baseline decides
