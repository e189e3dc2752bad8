"""Sequential stopping (mc run --until-decided): error rates and runs to a decision, by simulation of
Bernoulli campaigns (not the simulator).  Prints, for allowed rates 1 % and 3 % at 95 %:
false-PASS rate at p = allowed for the anytime-valid test and for naive repeated Clopper-Pearson looks,
and the runs to PASS at p = 0 against the fixed-N minimum.

    python benchmarks/bench_sequential.py [--sims 10000] [--look 10]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import stats

from mc.analysis.stats import SequentialTest, runs_needed


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sims", type=int, default=10_000)
    ap.add_argument("--look", type=int, default=10, help="runs per chunk (one look per chunk)")
    ap.add_argument("--nmax", type=int, default=1000)
    a = ap.parse_args()
    rng = np.random.default_rng(0)
    for allowed in (0.01, 0.03):
        test = SequentialTest(allowed, 0.95)
        n = np.arange(a.look, a.nmax + 1, a.look)
        for p in (allowed, 0.0, 5 * allowed):
            fails = rng.random((a.sims, a.nmax)) < p
            k = np.cumsum(fails, axis=1)[:, n - 1]
            ev = test.log_evidence(k, n[None, :]) >= test.threshold
            dec = ev & (k != allowed * n[None, :])
            first = np.where(dec.any(1), dec.argmax(1), -1)
            rows = np.arange(a.sims)
            fp = (first >= 0) & (k[rows, np.maximum(first, 0)] < allowed * n[np.maximum(first, 0)])
            nstop = np.where(first < 0, a.nmax, n[np.maximum(first, 0)])
            cp_pass = stats.beta.ppf(0.95, k + 1, n[None, :] - k) < allowed
            naive = cp_pass.any(1)
            print(
                f"allowed {allowed:.0%}  true p {p:.3f}: sequential PASS {fp.mean():.4f}, "
                f"decided {np.mean(first >= 0):.4f}, mean runs {nstop.mean():.0f}; "
                f"naive repeated CP PASS {naive.mean():.4f}"
            )
        print(
            f"allowed {allowed:.0%}: runs to PASS at p = 0: sequential {test.runs_to_pass_clean()} "
            f"(looking every run; {int(np.ceil(test.runs_to_pass_clean() / a.look) * a.look)} with chunks of "
            f"{a.look}), fixed-N {runs_needed(allowed, 0.95)}"
        )


if __name__ == "__main__":
    main()
