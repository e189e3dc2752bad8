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
statistics of the fast path are those of the engine.  The limit states, the spec and the seed loop are
the test oracle tests/oracles/rare_cases.py (this script prints its table).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "oracles"))

from rare_cases import CASES, METHODS, QUICK, table  # noqa: E402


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
