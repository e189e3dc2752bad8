"""Validation of ``mc rare`` on known limit states (mc.campaign.fake.LimitStateRunner) in the 10-D standard
normal space of a spec of untruncated normals; the margins are the project's own (alpha_bounded and
alpha_prev_bounded of pipelines/requirements.toml through mc.analysis.limit_state).

For every limit state, exact p_f and method it runs the estimate over many seeds and prints: the mean
estimate over the truth, the empirical CV (sample std of the estimates / exact p_f), the RMS of the
reported CVs, their ratio, the share of seeds whose 95 % interval covers the truth, the mean calls, and
the seeds that gave no estimate.

    python benchmarks/rare_validation.py                  # the full table (20 seeds)
    python benchmarks/rare_validation.py --quick          # a reduced table (what the quick test runs)
    python benchmarks/rare_validation.py --path runner    # every call through Case + runner (slower)

``--path vector`` (default) computes each batch's summary at once from the input rows
(``LimitStateRunner.summary_of_rows``); ``--path runner`` flies every call's Case through the runner and
the engine's summary normalisation in this process; ``--path engine`` writes every batch as a campaign.
The three give the same margins, hence the same estimates (tests/campaign/test_rare.py checks it), so the
statistics of the fast path are those of the engine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import tempfile
import time
from pathlib import Path

import numpy as np

SPEC = """base = "paper_table"
description = "10 untruncated normals: the standard normal space of the known limit states"
[params]
omega0_radps = { dist = "normal", mean = [0.0, 0.0, 0.1], sigma = 0.005 }
dv_r1_mps = { dist = "normal", sigma = 0.005 }
dv_r3_mps = { dist = "normal", sigma = 0.005 }
phi_deg = { dist = "normal", sigma = 1.0, shared = true }
"""

# (label, kind, exact p_f, curvature, max runs)
CASES = [
    ("linear", "linear", 1e-3, 0.0, 5000),
    ("linear", "linear", 1e-4, 0.0, 5000),
    ("linear", "linear", 1e-6, 0.0, 8000),
    ("parabolic c=+0.3", "parabolic", 1e-4, 0.3, 5000),
    ("parabolic c=+0.3", "parabolic", 1e-6, 0.3, 8000),
    ("parabolic c=-0.1", "parabolic", 1e-4, -0.1, 5000),
    ("two regions", "two_sided", 1e-4, 0.0, 5000),
    ("pass/fail flag", "flag", 1e-4, 0.0, 5000),
    ("parabolic c=+0.1", "parabolic", 1e-4, 0.1, 5000),
    ("parabolic c=+0.1", "parabolic", 1e-6, 0.1, 8000),
]
QUICK = [CASES[1], CASES[4]]
METHODS = ("subset", "ce-is", "nais")


def spec():
    from mc.campaign.spec import parse_spec

    return parse_spec(SPEC, "benchmarks/rare_validation.py:SPEC")


def margins_fn():
    """The analysis layer's margins of the two alpha criteria of pipelines/requirements.toml."""
    from mc.analysis.limit_state import limit_state
    from mc.analysis.requirements import load_requirements

    reqs = load_requirements()
    keep = ("alpha_bounded", "alpha_prev_bounded")
    # the two alpha criteria name no case.X / nominal.X quantity: nothing of the file's refs is left to resolve
    reqs = dataclasses.replace(reqs, criteria=tuple(c for c in reqs.criteria if c.name in keep), refs=())

    def margins(df):
        ls = limit_state(df, reqs)
        return ls.margins.assign(g=ls.g)

    return margins


def batches_for(path: str, sp, runner, tmp: Path | None, tag: str):
    from mc.campaign.api import CampaignOptions
    from mc.campaign.fake import LimitStateBatches
    from mc.campaign.rare import DirectBatches, EngineBatches

    if path == "vector":
        return LimitStateBatches(runner)
    if path == "runner":
        return DirectBatches(sp, runner)
    return EngineBatches(sp, tmp / tag, CampaignOptions(history="none"), runner)


def one_estimate(kind, p_true, curvature, method, seed, max_runs, path="vector", per_level=1000, tmp=None):
    """One rare-event estimate of a known limit state; returns the RareResult."""
    from mc.campaign.fake import LimitStateRunner, beta_for
    from mc.campaign.rare import RareSettings, estimate

    sp = spec()
    beta = beta_for(kind, p_true / (2.0 if kind == "two_sided" else 1.0), 10, curvature)
    runner = LimitStateRunner.for_spec(sp, kind, beta if kind != "two_sided" else beta_for("linear", p_true / 2, 10))
    if kind == "parabolic":
        runner = dataclasses.replace(runner, curvature=curvature)
    st = RareSettings(method, max_runs, seed=seed, per_level=per_level)
    return estimate(sp, margins_fn(), st, batches_for(path, sp, runner, tmp, f"{method}-{seed}")), runner


def table(cases, seeds: int, path: str, methods=METHODS, on_row=None) -> list[dict]:
    """Run every case x method over ``seeds`` seeds; returns one row per case and method (each also
    passed to ``on_row`` as soon as it is done)."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, kind, p, c, max_runs in cases:
            for m in methods:
                t0 = time.perf_counter()
                P, C, N, covered, fails = [], [], [], [], 0
                for s in range(1, seeds + 1):
                    res, runner = one_estimate(kind, p, c, m, s, max_runs, path, tmp=Path(tmp))
                    truth = runner.exact_pf()
                    if res.status != "converged":
                        fails += 1
                        P.append(0.0 if res.status == "no_failure" else math.nan)
                        covered.append(res.ci95[0] <= truth <= res.ci95[1])
                        N.append(res.n_calls)
                        continue
                    P.append(res.p_f)
                    C.append(res.cov)
                    N.append(res.n_calls)
                    covered.append(res.ci95[0] <= truth <= res.ci95[1])
                P = np.asarray(P, float)
                ok = P[np.isfinite(P)]
                emp = float(np.std(ok, ddof=1) / truth) if len(ok) > 1 else math.nan
                rep = float(np.sqrt(np.mean(np.square(C)))) if C else math.nan
                rows.append(
                    {
                        "case": label,
                        "p_true": truth,
                        "method": m,
                        "seeds": seeds,
                        "mean_ratio": float(np.mean(ok) / truth) if len(ok) else math.nan,
                        "cv_emp": emp,
                        "cv_rep": rep,
                        "ratio": emp / rep if rep > 0 else math.nan,
                        "coverage": float(np.mean(covered)),
                        "calls": float(np.mean(N)),
                        "max_runs": max_runs,
                        "no_estimate": fails,
                        "wall_s": time.perf_counter() - t0,
                    }
                )
                if on_row is not None:
                    on_row(rows[-1])
    return rows


def verdicts(r: dict) -> str:
    """Which of the issue's criteria the row meets."""
    out = []
    out.append("CV-match" if 1 / 1.5 <= r["ratio"] <= 1.5 else "CV-MISMATCH")
    out.append("cover" if r["coverage"] >= 0.85 else "UNDERCOVER")
    p = r["p_true"]
    tgt = 0.3 if math.isclose(p, 1e-4, rel_tol=0.05) else 0.5 if math.isclose(p, 1e-6, rel_tol=0.05) else None
    if tgt is not None:
        met = r["cv_emp"] <= tgt and r["calls"] <= r["max_runs"] and r["no_estimate"] == 0
        out.append(f"target CV<={tgt}: {'met' if met else 'MISSED'}")
    return ", ".join(out)


def format_row(r: dict) -> str:
    return (
        f"{r['case']:<17} {r['p_true']:>9.2e} {r['method']:<7} {r['seeds']:>5} {r['mean_ratio']:>9.3f} "
        f"{r['cv_emp']:>7.3f} {r['cv_rep']:>7.3f} {r['ratio']:>6.2f} {r['coverage']:>7.2f} {r['calls']:>6.0f} "
        f"{r['no_estimate']:>6}  {verdicts(r)}"
    )


HEAD = (
    f"{'limit state':<17} {'p_f exact':>9} {'method':<7} {'seeds':>5} {'mean/true':>9} {'CV emp':>7} "
    f"{'CV rep':>7} {'ratio':>6} {'cover95':>7} {'calls':>6} {'no est':>6}  verdict"
)


def format_table(rows: list[dict]) -> str:
    return "\n".join([HEAD, "-" * len(HEAD), *(format_row(r) for r in rows)])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--cases", default=None, help="comma-separated indices into CASES (default all)")
    ap.add_argument("--quick", action="store_true", help="two limit states")
    ap.add_argument("--path", choices=("vector", "runner", "engine"), default="vector")
    ap.add_argument("--methods", default=",".join(METHODS))
    a = ap.parse_args(argv)
    cases = QUICK if a.quick else CASES
    if a.cases:
        cases = [CASES[int(i)] for i in a.cases.split(",")]
    seeds = a.seeds
    t0 = time.perf_counter()
    print(f"known limit states, d = 10, per level / stage 1000 calls, p0 = 0.1, path {a.path}")
    print(HEAD)
    print("-" * len(HEAD), flush=True)
    table(cases, seeds, a.path, tuple(a.methods.split(",")), on_row=lambda r: print(format_row(r), flush=True))
    print(
        "CV emp = sample std of the estimates / exact p_f; CV rep = RMS of the reported CVs; cover95 = share of "
        "seeds whose 95 % interval holds the exact p_f; no est = seeds without an estimate (budget, no failure)"
    )
    print(f"wall {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
