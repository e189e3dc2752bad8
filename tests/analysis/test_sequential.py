"""Sequential stopping (``mc run --until-decided``): the anytime-valid test keeps its error rates under
repeated looks (simulated Bernoulli campaigns, not the simulator), and the engine stops on a decision."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from mc.analysis.stats import SequentialTest, runs_needed

ROOT = Path(__file__).resolve().parents[2]
N_SIM = 10_000
N_MAX = 1000
LOOK_EVERY = 10  # one look per chunk of 10 runs


def _simulate(p_true, allowed=0.01, confidence=0.95, seed=0):
    """First decision of each of N_SIM simulated campaigns (looks every LOOK_EVERY runs up to N_MAX)."""
    rng = np.random.default_rng(seed)
    test = SequentialTest(allowed, confidence)
    fails = rng.random((N_SIM, N_MAX)) < p_true
    n = np.arange(LOOK_EVERY, N_MAX + 1, LOOK_EVERY)
    k = np.cumsum(fails, axis=1)[:, n - 1]
    ev = test.log_evidence(k, n[None, :]) >= test.threshold
    passing = ev & (k < allowed * n[None, :])
    failing = ev & (k > allowed * n[None, :])
    decided = passing | failing
    first = np.where(decided.any(axis=1), decided.argmax(axis=1), -1)
    rows = np.arange(N_SIM)
    verdict = np.where(first < 0, "INCONCLUSIVE", np.where(passing[rows, np.maximum(first, 0)], "PASS", "FAIL"))
    n_stop = np.where(first < 0, N_MAX, n[np.maximum(first, 0)])
    return verdict, n_stop


@pytest.mark.parametrize("p_true", [0.01, 0.02])
def test_false_pass_rate_at_or_above_the_allowed_rate(p_true):
    """Acceptance: >= 1e4 simulated campaigns at a true rate = the allowed rate (and above it) give a
    false-PASS rate <= 1 - confidence, although the test looks after every chunk."""
    verdict, _ = _simulate(p_true)
    k = int((verdict == "PASS").sum())
    upper = stats.beta.ppf(0.999, k + 1, N_SIM - k)  # the rate itself, not just the point estimate
    print(f"p_true={p_true}: false PASS {k}/{N_SIM} = {k / N_SIM:.4f} (99.9 % upper {upper:.4f})")
    assert upper <= 0.05


def test_false_fail_rate_at_the_allowed_rate():
    verdict, _ = _simulate(0.01, seed=1)
    k = int((verdict == "FAIL").sum())
    assert stats.beta.ppf(0.999, k + 1, N_SIM - k) <= 0.05


def test_sequential_pass_implies_the_fixed_n_pass():
    """The anytime-valid boundary is stricter than the fixed-N one: a sequential PASS at (k, n) is always
    a Clopper-Pearson PASS at the same n, so `mc check` on a campaign stopped by PASS agrees."""
    test = SequentialTest(0.01, 0.95)
    for n in range(1, 1500, 7):
        for k in range(0, min(8, n) + 1):
            if test.verdict(k, n) == "PASS":
                assert stats.beta.ppf(0.95, k + 1, n - k) < 0.01, (k, n)
            if test.verdict(k, n) == "FAIL":
                assert stats.beta.ppf(0.05, k, n - k + 1) > 0.01, (k, n)


def test_expected_runs_to_pass_at_rate_zero():
    """At a true rate 0 every campaign passes at the same look: 334 runs looking after every run (340 with
    chunks of 10), against the fixed-N minimum of 299 (0 failures in 299 runs at 1 %, 95 %)."""
    test = SequentialTest(0.01, 0.95)
    assert test.runs_to_pass_clean() == 334 and runs_needed(0.01, 0.95) == 299
    verdict, n_stop = _simulate(0.0)
    assert (verdict == "PASS").all() and (n_stop == 340).all()
    # a bad design (true rate 10 %) is stopped early
    verdict, n_stop = _simulate(0.10, seed=2)
    print(f"true rate 10 %: FAIL in {np.mean(verdict == 'FAIL'):.3f} of campaigns, mean runs {n_stop.mean():.0f}")
    assert np.mean(verdict == "FAIL") > 0.99 and n_stop.mean() < 120


def test_engine_stops_on_a_decision(tmp_path):
    from mc.campaign import run_campaign
    from mc.campaign.fake import FakeRunner
    from mc.cli.campaign import sequential_stop

    spec = tmp_path / "s.toml"
    spec.write_text(
        'base = "paper_table"\ndesign = "random"\n[params]\nthrust_N = { dist = "normal", '
        "sigma_rel = 0.02, truncate_sigma = 3 }\n"
    )
    req = tmp_path / "r.toml"
    req.write_text('[[check]]\nname = "completed"\ncolumn = "status"\nop = "=="\nvalue = 0\nreason = "r"\n')
    # every run fails -> FAIL at an early look; later chunks are never run
    stop, state = sequential_stop(req, 0.01, 0.95, log=lambda m: None)
    res = run_campaign(
        spec,
        400,
        tmp_path / "bad",
        runner=FakeRunner(fail_ids=frozenset(range(400))),
        chunk_size=10,
        progress="none",
        stop=stop,
    )
    assert res.stopped and state["verdict"] == "FAIL" and res.n_done < 60
    assert json.loads((tmp_path / "bad" / "manifest.json").read_text())["status"] == "stopped"
    # no failure -> PASS after 340 runs (chunks of 10), not 400
    stop, state = sequential_stop(req, 0.01, 0.95, log=lambda m: None)
    res = run_campaign(spec, 400, tmp_path / "good", runner=FakeRunner(), chunk_size=10, progress="none", stop=stop)
    assert res.stopped and state["verdict"] == "PASS" and state["n"] == 340 and res.n_done == 340
    # a campaign stopped by the sequential rule is decided, not incomplete: mc check judges its runs
    from mc.analysis.check import check

    (tmp_path / "good" / "sequential.json").write_text(json.dumps(state))
    res = check(tmp_path / "good", req, 0.01, 0.95, print_table=False)
    assert not res.incomplete and res.verdict == "PASS" and res.overall.n == 340


def test_check_uses_the_sequential_verdict(tmp_path):
    """A campaign run with --until-decided that ends undecided at N is not a PASS by a fixed-N bound on its
    runs (that would inflate the false-PASS rate after the looks); a sequential PASS stays a PASS."""
    from tests.helpers.fake_campaign import make_fake_campaign
    from mc.analysis.check import check

    req = tmp_path / "r.toml"
    req.write_text('[[check]]\nname = "completed"\ncolumn = "status"\nop = "=="\nvalue = 0\nreason = "r"\n')
    info = make_fake_campaign(tmp_path / "c", 200, histories=False, violate={"failed": [17]})
    assert check(info["path"], req, 0.03, 0.95, print_table=False).verdict == "PASS"  # fixed N: 1/200
    seq = {"k": 1, "n": 200, "verdict": "INCONCLUSIVE", "allowed": 0.03, "confidence": 0.95}
    (tmp_path / "c" / "sequential.json").write_text(json.dumps(seq))
    res = check(info["path"], req, 0.03, 0.95, print_table=False)
    assert res.verdict == "INCONCLUSIVE" and res.exit_code == 1
    (tmp_path / "c" / "sequential.json").write_text(json.dumps({**seq, "verdict": "PASS"}))
    assert check(info["path"], req, 0.03, 0.95, print_table=False).verdict == "PASS"
