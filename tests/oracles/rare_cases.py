"""Known limit states for ``mc rare`` (mc.campaign.fake.LimitStateRunner) in the 10-D standard normal space
of a spec of untruncated normals, with the project's own margins (alpha_bounded and alpha_prev_bounded of
pipelines/requirements.toml through mc.analysis.limit_state): the oracle that tests/campaign/test_rare.py,
tests/campaign/test_worst_case_search.py and benchmarks/rare_validation.py (which prints the full table)
share.  :func:`table` runs every case and method over seeds against the exact p_f."""

from __future__ import annotations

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

    return parse_spec(SPEC, "tests/oracles/rare_cases.py:SPEC")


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
