"""Fidelity re-flights (issue 27 part 4): mc fidelity re-flies the failing runs and a sample of the passing ones
with case fields replaced (campaign layer, mc.campaign.reflight.refly_fidelity); mc check reads the rows and
gives the paired analysis (mc.analysis.fidelity).  The model stand-in: the synthetic runner, whose planted
violations change when the replaced field (tether_damping_Ns here; tether_nodes once the model has it) is set."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from tests.helpers.fake_campaign import make_fake_campaign
from mc.analysis.check import check
from mc.analysis.fidelity import paired_difference
from mc.campaign.fake import SyntheticRunner, run_id_of
from mc.campaign.reflight import choose_sample, read_fidelity, refly_fidelity
from mc.campaign.rerun import parse_case_sets, rerun
from mc.cli import main
from mc.errors import InputError

REQ = Path(__file__).resolve().parents[2] / "pipelines" / "requirements.toml"
VIOLATE = {"spin": [5, 7], "alpha": [11]}
SETS = {"tether_damping_Ns": 3.0}


class MassRunner:
    """The campaign's synthetic runner; with the field set, run 7's violation disappears and run 2 fails."""

    def __init__(self):
        self.seen = []

    def __call__(self, case):
        rid = run_id_of(case)
        on = case.tether_damping_Ns == SETS["tether_damping_Ns"]
        self.seen.append((rid, on))
        v = {k: [r for r in ids if not (on and r == 7)] for k, ids in VIOLATE.items()}
        if on:
            v["spin"].append(2)
        return SyntheticRunner(seed=0, n_out=11, violate=tuple((k, tuple(i)) for k, i in v.items()))(case)


@pytest.fixture(scope="module")
def camp(tmp_path_factory):
    return make_fake_campaign(tmp_path_factory.mktemp("fid") / "c", 40, n_t=11, chunk_size=20, violate=VIOLATE)


def test_refly_fidelity_table_tests_and_check(camp):
    path = camp["path"]
    before = {p.name: p.stat().st_mtime_ns for p in Path(path).rglob("*") if p.is_file()}
    pool = sorted(set(range(40)) - {5, 7, 11})
    some = choose_sample(pool, 10, seed=1)
    assert some == choose_sample(pool, 10, seed=1) and len(set(some)) == 10 and set(some) <= set(pool)
    passing = choose_sample(pool, 40, seed=1)  # more than the 37 passing runs: all of them
    assert passing == pool
    runner = MassRunner()
    df = refly_fidelity(path, {"failing": [5, 7, 11], "passing": passing}, SETS, runner=runner, info={"seed": 1})
    assert len(df) == 80 and sorted(runner.seen) == sorted((r, on) for r in range(40) for on in (False, True))
    after = {p.name: p.stat().st_mtime_ns for p in Path(path).rglob("*") if p.is_file()}
    assert {k for k in after if k not in before or after[k] != before[k]} <= {
        "fidelity.parquet",
        "fidelity.json",
        ".mc-lock",
    }
    rows, meta = read_fidelity(path)
    assert meta["sets"] == SETS and meta["strata"]["failing"] == [5, 7, 11] and len(rows) == 80
    res = check(path, REQ, print_table=False)
    f = res.fidelity
    assert f.table == {"fail_fail": 2, "fail_pass": 1, "pass_fail": 1, "pass_pass": 36}
    flips = {r["run_id"]: (r["before"], r["after"]) for r in f.per_run if r["before"] != r["after"]}
    assert flips == {7: ("FAIL", "PASS"), 2: ("PASS", "FAIL")}
    assert f.not_reproduced == ()  # the reference re-flight repeats every stored verdict
    assert f.mcnemar["p_two_sided"] == pytest.approx(1.0)  # 1 vs 1 discordant
    assert f.difference["estimate"] == 0.0 and "conditional" in f.difference["method"]  # a census: paired campaign
    assert "fidelity (tether_damping_Ns=3.0): 2 of 3 failing runs still fail" in res.table()
    d = json.loads(res.to_json())["fidelity"]
    assert d["table"]["fail_pass"] == 1 and [c["output"] for c in d["changes"]][0] == "omega_final"
    spin = next(c for c in f.changes if c["output"] == "omega_final")
    assert spin["n"] > 0 and math.isfinite(spin["median_diff"])


def test_paired_difference_exact_intervals_against_scipy():
    # census (paired campaign): b = 7 fail only after, c = 2 only before, N = 1000
    d = paired_difference((0, 2), (7, 0), m=990, n_passing=990, n_runs=1000, confidence=0.95)
    ci = stats.binomtest(7, 9).proportion_ci(0.95, method="exact")
    assert d["estimate"] == pytest.approx(0.005, rel=1e-12)
    assert d["interval"] == pytest.approx([9 * (2 * ci.low - 1) / 1000, 9 * (2 * ci.high - 1) / 1000], rel=1e-12)
    # stratified: 18 failing (census, 5 pass after), 200 of 4982 passing sampled, 1 fails after
    d = paired_difference((0, 5), (1, 0), m=200, n_passing=4982, n_runs=5000, confidence=0.95)
    ci = stats.binomtest(1, 200).proportion_ci(0.95, method="exact")
    assert d["estimate"] == pytest.approx((4982 / 200 - 5) / 5000, rel=1e-12)
    assert d["interval"][0] == pytest.approx((4982 * ci.low - 5) / 5000, rel=1e-12)
    assert d["interval"][1] == pytest.approx((4982 * ci.high - 5) / 5000, rel=1e-12)
    assert 0 < d["p_no_change"] <= 1
    # flips both ways in the sample: Bonferroni, wider than either one-way interval
    d2 = paired_difference((0, 5), (1, 1), m=200, n_passing=4982, n_runs=5000, confidence=0.95)
    assert d2["interval"][0] < d["interval"][0] and "Bonferroni" in d2["method"] and "p_no_change" not in d2


def test_stratified_interval_covers_by_simulation():
    """The stratified interval's coverage of the campaign's true difference, by simulation: >= 95 % - 3 sd."""
    rng = np.random.default_rng(3)
    n_p, m, c, k_true, reps = 2000, 100, 3, 40, 400  # 40 of the 2000 passing runs truly flip
    truth = (k_true - c) / (n_p + 20)
    flips = np.zeros(n_p, bool)
    flips[:k_true] = True
    hit = 0
    for _ in range(reps):
        b = int(flips[rng.choice(n_p, m, replace=False)].sum())
        lo, hi = paired_difference((0, c), (b, 0), m, n_p, n_p + 20, 0.95)["interval"]
        hit += lo <= truth <= hi
    assert hit / reps >= 0.95 - 3 * math.sqrt(0.95 * 0.05 / reps)


def test_sets_are_validated_by_the_case_metadata(camp, capsys):
    with pytest.raises(InputError, match="--set: tether_damping_Ns: must be >= 0"):
        parse_case_sets(["tether_damping_Ns=-1"], load_base(camp))
    with pytest.raises(InputError, match="--set: no_such_field: unknown parameter"):
        parse_case_sets(["no_such_field=1"], load_base(camp))
    n_files = len(list(Path(camp["path"]).rglob("*")))
    assert main(["fidelity", str(camp["path"]), "--set", "rtol=abc", "--requirements", str(REQ)]) == 2
    assert main(["rerun", str(camp["path"]), "--run", "3", "--set", "masses_kg=[1,2]"]) == 2
    err = capsys.readouterr().err
    assert "mc fidelity: error: --set: rtol: expected a number" in err
    assert "mc rerun: error: --set: masses_kg: expected a list of 3 numbers" in err
    assert len(list(Path(camp["path"]).rglob("*"))) == n_files  # nothing written


def test_rerun_with_sets_flies_the_replaced_case(camp):
    runner = MassRunner()
    rerun(camp["path"], 7, runner=runner, sets={"tether_damping_Ns": 3.0})
    rerun(camp["path"], 7, runner=runner)
    assert runner.seen == [(7, True), (7, False)]


def load_base(camp):
    from mc.campaign.api import spec_from_manifest

    return spec_from_manifest(camp["path"])[1].base
