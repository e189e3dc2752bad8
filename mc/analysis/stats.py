"""Small exact statistics for the verdict: Clopper-Pearson bounds, the number of runs needed
to claim a failure rate, and distribution-free (order-statistic) tolerance bounds."""
from __future__ import annotations

import math

import numpy as np
from scipy import stats

__all__ = ["cp_upper", "cp_lower", "runs_needed", "order_stat_index", "tolerance_bound",
           "runs_needed_tolerance", "PASS", "FAIL", "INCONCLUSIVE", "verdict", "clean_runs_to_pass",
           "failures_to_fail"]

PASS, FAIL, INCONCLUSIVE = "PASS", "FAIL", "INCONCLUSIVE"


def cp_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper bound on a binomial rate with k failures in n runs.

    Same as ``scipy.stats.binomtest(k, n, alternative='less').proportion_ci(confidence,
    method='exact').high``.  With n = 0 nothing is known: 1.
    """
    if n <= 0:
        return 1.0
    if not 0 <= k <= n:
        raise ValueError(f"k={k} outside [0, n={n}]")
    if k == n:
        return 1.0
    return float(stats.beta.ppf(confidence, k + 1, n - k))


def cp_lower(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson lower bound (alternative='greater')."""
    if n <= 0 or k == 0:
        return 0.0
    return float(stats.beta.ppf(1.0 - confidence, k, n - k + 1))


def runs_needed(rate: float, confidence: float = 0.95) -> int:
    """Smallest n with 1 - (1 - rate)^n >= confidence: zero failures in n runs then bound the
    failure rate at ``rate`` (the rule of three, generalised; 299 for 1 % at 95 %)."""
    if not 0 < rate < 1 or not 0 < confidence < 1:
        raise ValueError("rate and confidence must be in (0, 1)")
    n = math.ceil(math.log1p(-confidence) / math.log1p(-rate))
    # guard the float edge: make sure the inequality holds and n-1 does not
    while 1.0 - (1.0 - rate) ** n < confidence:
        n += 1
    while n > 1 and 1.0 - (1.0 - rate) ** (n - 1) >= confidence:
        n -= 1
    return n


def order_stat_index(n: int, coverage: float, confidence: float) -> int | None:
    """Largest r (1-based) such that the r-th smallest of n i.i.d. values is a lower bound
    below which at most (1 - coverage) of the population lies, with the given confidence:

        P(X_(r) <= q_{1-coverage}) = P(Binom(n, 1 - coverage) >= r) >= confidence.

    None when even r = 1 (the minimum) does not reach the confidence, i.e. n is too small.
    By symmetry the upper bound is the r-th largest.
    """
    if n <= 0:
        return None
    p = 1.0 - coverage
    # P(B >= r) = sf(r - 1); decreasing in r.
    r = np.arange(1, n + 1)
    ok = stats.binom.sf(r - 1, n, p) >= confidence
    if not ok[0]:
        return None
    return int(r[ok][-1])


def runs_needed_tolerance(coverage: float, confidence: float) -> int:
    """Smallest n for which the sample minimum is a (coverage, confidence) lower bound
    (n >= ln(1 - confidence) / ln(coverage); 299 for 99 % / 95 %)."""
    return runs_needed(1.0 - coverage, confidence)


def tolerance_bound(values, coverage: float = 0.99, confidence: float = 0.95, side: str = "lower"):
    """Distribution-free one-sided tolerance bound.

    ``side='lower'``: with probability >= confidence, at least ``coverage`` of all runs have a
    value >= the returned bound.  Non-finite values (failed runs) are counted as the worst
    possible value (-inf for a lower bound, +inf for an upper bound), never dropped, so the
    bound is conservative.  Returns ``(bound, r, n)``; bound is None when n is too small.
    """
    x = np.asarray(values, dtype=float).ravel()
    n = x.size
    worst = -np.inf if side == "lower" else np.inf
    x = np.where(np.isfinite(x), x, worst)
    r = order_stat_index(n, coverage, confidence)
    if r is None:
        return None, None, n
    xs = np.sort(x)
    bound = xs[r - 1] if side == "lower" else xs[n - r]
    return float(bound), r, n


def verdict(k: int, n: int, allowed: float, confidence: float = 0.95) -> str:
    """Three-state verdict on a failure rate p from k failures in n runs against ``allowed``:

    PASS when the one-sided Clopper-Pearson upper bound at ``confidence`` is below ``allowed``
    (p < allowed is shown), FAIL when the lower bound is above it (p > allowed is shown), else
    INCONCLUSIVE: the data do not decide either way (e.g. 0 failures in 40 runs at 1 %).
    """
    if cp_upper(k, n, confidence) < allowed:
        return PASS
    if cp_lower(k, n, confidence) > allowed:
        return FAIL
    return INCONCLUSIVE


def clean_runs_to_pass(k: int, n: int, allowed: float, confidence: float = 0.95) -> int:
    """Smallest m >= 0 such that k failures in n + m runs (m further clean runs) give PASS."""
    if cp_upper(k, n, confidence) < allowed:
        return 0
    lo, hi = 0, 1                        # invariant: lo does not pass, hi is a candidate
    while cp_upper(k, n + hi, confidence) >= allowed:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if cp_upper(k, n + mid, confidence) < allowed:
            hi = mid
        else:
            lo = mid
    return hi


def failures_to_fail(k: int, n: int, allowed: float, confidence: float = 0.95) -> int:
    """Smallest j >= 0 such that j further runs, all failing, give FAIL."""
    j = 0
    while cp_lower(k + j, n + j, confidence) <= allowed:
        j += 1
    return j
