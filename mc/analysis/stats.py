"""Small exact statistics for the verdict: Clopper-Pearson bounds, the number of runs needed
to claim a failure rate, and distribution-free (order-statistic) tolerance bounds."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats

__all__ = [
    "cp_upper",
    "cp_lower",
    "runs_needed",
    "order_stat_index",
    "tolerance_bound",
    "runs_needed_tolerance",
    "PASS",
    "FAIL",
    "INCONCLUSIVE",
    "verdict",
    "clean_runs_to_pass",
    "failures_to_fail",
    "runs_for_failures",
    "failures_allowed",
    "acceptance_level",
    "plan_table",
    "cannot_pass_warning",
    "SequentialTest",
    "cp_coverage",
    "coverage_ok",
    "Convergence",
]

PASS, FAIL, INCONCLUSIVE = "PASS", "FAIL", "INCONCLUSIVE"


def cp_upper(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson upper bound on a binomial rate with k failures in n runs.

    Same as ``scipy.stats.binomtest(k, n, alternative='less').proportion_ci(confidence,
    method='exact').high``.  With n = 0 nothing is known: 1.

    Parameters
    ----------
    k : int
        Failures, 0..n.
    n : int
        Runs.
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    float
        The bound, in [0, 1].

    Raises
    ------
    ValueError
        k outside [0, n].
    """
    if n <= 0:
        return 1.0
    if not 0 <= k <= n:
        raise ValueError(f"k={k} outside [0, n={n}]")
    if k == n:
        return 1.0
    return float(stats.beta.ppf(confidence, k + 1, n - k))


def cp_lower(k: int, n: int, confidence: float = 0.95) -> float:
    """One-sided Clopper-Pearson lower bound (alternative='greater'); 0 with no failure or no run.

    Parameters
    ----------
    k : int
        Failures, 0..n.
    n : int
        Runs.
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    float
        The bound, in [0, 1].
    """
    if n <= 0 or k == 0:
        return 0.0
    return float(stats.beta.ppf(1.0 - confidence, k, n - k + 1))


def runs_needed(rate: float, confidence: float = 0.95) -> int:
    """Smallest n with 1 - (1 - rate)^n >= confidence.

    Zero failures in n runs then bound the failure rate at ``rate`` (the rule of three, generalised; 299
    for 1 % at 95 %).

    Parameters
    ----------
    rate : float
        The failure rate to bound (0..1).
    confidence : float
        Confidence level (0..1).

    Returns
    -------
    int
        The number of runs.

    Raises
    ------
    ValueError
        rate or confidence outside (0, 1).
    """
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
    """Largest r (1-based) such that the r-th smallest of n i.i.d. values is a lower tolerance bound.

    Below it lies at most (1 - coverage) of the population, with the given confidence::

        P(X_(r) <= q_{1-coverage}) = P(Binom(n, 1 - coverage) >= r) >= confidence.

    By symmetry the upper bound is the r-th largest.

    Parameters
    ----------
    n : int
        Sample size.
    coverage : float
        Share of the population the bound covers (0..1).
    confidence : float
        Confidence level (0..1).

    Returns
    -------
    int or None
        r; None when even r = 1 (the minimum) does not reach the confidence, i.e. n is too small.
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
    """Smallest n for which the sample minimum is a (coverage, confidence) lower bound.

    n >= ln(1 - confidence) / ln(coverage); 299 for 99 % / 95 %.

    Parameters
    ----------
    coverage : float
        Share of the population the bound covers (0..1).
    confidence : float
        Confidence level (0..1).

    Returns
    -------
    int
        The number of runs.
    """
    return runs_needed(1.0 - coverage, confidence)


def tolerance_bound(values, coverage: float = 0.99, confidence: float = 0.95, side: str = "lower"):
    """Distribution-free one-sided tolerance bound.

    ``side='lower'``: with probability >= confidence, at least ``coverage`` of all runs have a value >= the
    returned bound.  Non-finite values (failed runs) are counted as the worst possible value (-inf for a
    lower bound, +inf for an upper bound), never dropped, so the bound is conservative.

    Parameters
    ----------
    values : array_like
        One value per run.
    coverage : float
        Share of the population the bound covers (0..1).
    confidence : float
        Confidence level (0..1).
    side : {'lower', 'upper'}
        Which bound.

    Returns
    -------
    tuple of (float or None, int or None, int)
        The bound, the order statistic r it is, and n; bound and r are None when n is too small.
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
    """Three-state verdict on a failure rate p from k failures in n runs against ``allowed``.

    PASS when the one-sided Clopper-Pearson upper bound at ``confidence`` is below ``allowed`` (p < allowed is
    shown), FAIL when the lower bound is above it (p > allowed is shown), else INCONCLUSIVE: the data do not
    decide either way (e.g. 0 failures in 40 runs at 1 %).

    Parameters
    ----------
    k : int
        Failures, 0..n.
    n : int
        Runs.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    str
        :data:`PASS`, :data:`FAIL` or :data:`INCONCLUSIVE`.
    """
    if cp_upper(k, n, confidence) < allowed:
        return PASS
    if cp_lower(k, n, confidence) > allowed:
        return FAIL
    return INCONCLUSIVE


def clean_runs_to_pass(k: int, n: int, allowed: float, confidence: float = 0.95) -> int:
    """Smallest m >= 0 such that k failures in n + m runs (m further clean runs) give PASS.

    Parameters
    ----------
    k : int
        Failures, 0..n.
    n : int
        Runs.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    int
        m (0 when the campaign passes already).
    """
    if cp_upper(k, n, confidence) < allowed:
        return 0
    lo, hi = 0, 1  # invariant: lo does not pass, hi is a candidate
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
    """Smallest j >= 0 such that j further runs, all failing, give FAIL.

    Parameters
    ----------
    k : int
        Failures, 0..n.
    n : int
        Runs.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    int
        j (0 when the campaign fails already).
    """
    j = 0
    while cp_lower(k + j, n + j, confidence) <= allowed:
        j += 1
    return j


def runs_for_failures(k: int, allowed: float, confidence: float = 0.95) -> int:
    """Smallest n such that k failures in n runs give PASS (Clopper-Pearson upper bound < allowed).

    The run counts of a verification plan: 852, 1440, 1970, 2473 for k = 0..3 at 99.73 % success and 90 %
    confidence (Hanson & Beard, NASA/TP-2010-216447); for k = 0 it equals :func:`runs_needed` up to the
    float edge of the bound.

    Parameters
    ----------
    k : int
        Failures.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    int
        The number of runs.

    Raises
    ------
    ValueError
        allowed or confidence outside (0, 1).
    """
    if not 0 < allowed < 1 or not 0 < confidence < 1:
        raise ValueError("allowed and confidence must be in (0, 1)")
    k = int(k)
    lo = max(k, 1)
    hi = max(2 * lo, runs_needed(allowed, confidence))
    while not cp_upper(k, hi, confidence) < allowed:
        lo, hi = hi, 2 * hi
    while hi - lo > 1:  # cp_upper falls with n: bisect for the first n that passes
        mid = (lo + hi) // 2
        if cp_upper(k, mid, confidence) < allowed:
            hi = mid
        else:
            lo = mid
    return hi if cp_upper(k, lo, confidence) >= allowed else lo


def failures_allowed(n: int, allowed: float, confidence: float = 0.95) -> int:
    """Largest k such that k failures in n runs still give PASS.

    Parameters
    ----------
    n : int
        Runs.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).

    Returns
    -------
    int
        k; -1 when even 0 failures do not pass.
    """
    k = -1
    while k + 1 <= n and cp_upper(k + 1, n, confidence) < allowed:
        k += 1
    return k


def acceptance_level(
    success: float | None = None,
    max_failure_rate: float | None = None,
    confidence: float | None = None,
    *,
    where: str = "",
    default: tuple[float, float] | None = None,
) -> tuple[float, float] | None:
    """The allowed failure rate and the confidence from either form of a requirement's verification level.

    A level is given as ``success`` (the probability a deployment meets every criterion, e.g. 0.9973) or as
    ``max_failure_rate`` (= 1 - success); one is derived from the other.  Both given and disagreeing (by more
    than 1e-12) is an error.  Missing parts come from ``default``.

    Parameters
    ----------
    success : float, optional
        The level as a success probability (0..1).
    max_failure_rate : float, optional
        The level as an allowed failure rate (0..1).
    confidence : float, optional
        Confidence of the claim (0..1).
    where : str
        What the error message names (a file and key, a CLI option).
    default : tuple of (float, float), optional
        (rate, confidence) for the parts not given.

    Returns
    -------
    tuple of (float, float) or None
        (allowed failure rate, confidence); None when neither a rate nor a default is there.

    Raises
    ------
    mc.errors.InputError
        A value outside (0, 1), or success and max_failure_rate that disagree; the message names ``where``.
    """
    from mc.errors import InputError

    pre = f"{where}: " if where else ""
    for name, v in (("success", success), ("max_failure_rate", max_failure_rate), ("confidence", confidence)):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not 0 < v < 1):
            raise InputError(f"{pre}{name}: must be a number in (0, 1), got {v!r}")
    if success is not None and max_failure_rate is not None and abs((1.0 - success) - max_failure_rate) > 1e-12:
        raise InputError(
            f"{pre}success = {success:g} and max_failure_rate = {max_failure_rate:g} disagree (success = 1 - "
            f"max_failure_rate); give one of them"
        )
    rate = max_failure_rate if max_failure_rate is not None else (1.0 - success if success is not None else None)
    if rate is None:
        if default is None:
            return None
        rate = default[0]
    conf = confidence if confidence is not None else (default[1] if default is not None else 0.95)
    return float(rate), float(conf)


def plan_table(allowed: float, confidence: float, k_max: int = 3) -> list[tuple[int, int]]:
    """The runs a PASS needs with k = 0..k_max failures (``mc plan``).

    Parameters
    ----------
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).
    k_max : int
        The most failures tabulated.

    Returns
    -------
    list of tuple of (int, int)
        (k, runs needed to PASS with k failures) for k = 0..k_max.
    """
    return [(k, runs_for_failures(k, allowed, confidence)) for k in range(int(k_max) + 1)]


def cannot_pass_warning(n: int, allowed: float, confidence: float, *, sequential: bool = False) -> str | None:
    """One line when a campaign of n runs cannot reach PASS even with 0 failures.

    Parameters
    ----------
    n : int
        The campaign's runs.
    allowed : float
        The allowed failure rate (0..1).
    confidence : float
        Confidence level of the bound (0..1).
    sequential : bool
        Judged by :class:`SequentialTest` looking after every run (a campaign that looks after every chunk
        needs a little more).

    Returns
    -------
    str or None
        The warning; None when n runs can reach PASS.
    """
    need = (
        SequentialTest(allowed, confidence).runs_to_pass_clean()
        if sequential
        else runs_for_failures(0, allowed, confidence)
    )
    if n >= need:
        return None
    how = "the anytime-valid sequential test needs" if sequential else "a PASS needs"
    return (
        f"{n} runs cannot reach PASS at {100 * (1 - allowed):.6g} % success / {100 * confidence:.6g} % "
        f"confidence: even with 0 failures {how} >= {need} runs (mc plan); the verdict can only be "
        f"INCONCLUSIVE or FAIL"
    )


# ---- sequential (anytime-valid) verdict ---------------------------------------------------------------
SEQ_PRIOR_A = 0.1
"""Shape a of the beta-binomial mixture's Beta(a, b) prior, b = a (1 - allowed) / allowed (prior mean =
the allowed rate).  a < 1 puts most prior mass near p = 0, so a clean campaign reaches PASS within ~12 %
of the fixed-N minimum (334 against 299 runs at 1 %, 95 %), while the tail keeps a bad design's FAIL quick
(~50 runs at a true rate of 10 %).  Chosen once from those two figures, not tuned on outcomes."""


class SequentialTest:
    """Anytime-valid verdict on a Bernoulli failure rate p against ``allowed`` (looks after every chunk).

    Beta-binomial mixture martingale (Robbins 1970; Howard, Ramdas, McAuliffe & Sekhon 2021, "Time-uniform,
    nonparametric, nonasymptotic confidence sequences", section on the beta-binomial mixture):

        M_n = [B(a + k, b + n - k) / B(a, b)] / [p0^k (1 - p0)^(n - k)],   p0 = allowed,

    is a non-negative martingale with mean 1 when p = p0, so by Ville's inequality P(sup_n M_n >= 1/alpha)
    <= alpha, alpha = 1 - confidence, however often one looks.  PASS when k/n < p0 and M_n >= 1/alpha,
    FAIL when k/n > p0 and M_n >= 1/alpha, else INCONCLUSIVE.  For p > p0 a PASS needs M_n(p) >= M_n(p0)
    (the likelihood falls with p above k/n), so the false-PASS rate is <= alpha for every p >= p0
    (tests/analysis/test_sequential.py checks it by simulation).  Runs must be i.i.d. (design random) and looked at
    in run order (a completed prefix), never in order of completion.
    """

    def __init__(self, allowed: float, confidence: float = 0.95, a: float = SEQ_PRIOR_A, b: float | None = None):
        if not 0 < allowed < 1 or not 0 < confidence < 1:
            raise ValueError("allowed and confidence must be in (0, 1)")
        self.allowed, self.confidence = float(allowed), float(confidence)
        self.a = float(a)
        self.b = float(b) if b is not None else self.a * (1.0 - allowed) / allowed
        self.threshold = math.log(1.0 / (1.0 - confidence))

    def log_evidence(self, k, n):
        """log M_n (vectorised over k, n)."""
        from scipy.special import betaln

        k = np.asarray(k, dtype=float)
        n = np.asarray(n, dtype=float)
        p0 = self.allowed
        return (
            betaln(self.a + k, self.b + n - k) - betaln(self.a, self.b) - (k * math.log(p0) + (n - k) * math.log1p(-p0))
        )

    def verdict(self, k: int, n: int) -> str:
        if n <= 0:
            return INCONCLUSIVE
        if self.log_evidence(k, n) >= self.threshold:
            if k < self.allowed * n:
                return PASS
            if k > self.allowed * n:
                return FAIL
        return INCONCLUSIVE

    def runs_to_pass_clean(self, k: int = 0, n: int = 0) -> int:
        """Further clean runs after (k, n) until PASS (looking after every run)."""
        m = 0
        while self.verdict(k, n + m) != PASS:
            m += 1
        return m


# ---- does Clopper-Pearson keep its coverage under the campaign's design? ------------------------------
def _design_units(design: str, reps: int, n: int, dim: int, rng) -> np.ndarray:
    """(reps, n, dim) unit-cube points: i.i.d. uniform ('random') or Latin hypercube ('lhs': each column a
    random permutation of the n strata with a uniform offset inside each, McKay, Beckman & Conover 1979)."""
    U = rng.random((reps, n, dim))
    if design == "lhs":
        perm = np.argsort(rng.random((reps, n, dim)), axis=1)
        U = (perm + U) / n
    return U


def cp_coverage(
    n: int,
    design: str = "lhs",
    *,
    rates=(0.001, 0.005, 0.01, 0.03),
    dim: int = 6,
    reps: int = 400,
    confidence: float = 0.95,
    seed: int = 0,
) -> list[dict]:
    """Simulated coverage of the one-sided Clopper-Pearson upper bound when the n runs come from ``design``.

    The output is a failure indicator, a threshold exceedance of a smooth function of the inputs (as every
    pass/fail criterion is), of two kinds with an exactly known failure probability p: ``additive``:
    1{sum_j w_j z_j > c}, z_j = Phi^-1(u_j), sum w_j^2 = 1 (p = 1 - Phi(c)), the case where stratification
    changes the variance most; ``corner``: 1{z_1 > c and z_2 > c} (p = (1 - Phi(c))^2), an interaction.

    Parameters
    ----------
    n : int
        Runs per simulated campaign.
    design : {'lhs', 'random'}
        Sampling design of the simulated campaigns.
    rates : sequence of float
        True failure probabilities simulated.
    dim : int
        Inputs of the simulated campaigns.
    reps : int
        Simulated campaigns per rate and kind.
    confidence : float
        Level of the bound (0..1).
    seed : int
        Seed of the simulation.

    Returns
    -------
    list of dict
        Per rate and kind: the share of ``reps`` campaigns whose bound is >= p (nominal: ``confidence``)
        with its binomial standard error, and the variance of k relative to the binomial's.
    """
    rng = np.random.default_rng(seed)
    w = np.linspace(1.0, 2.0, dim)
    w /= np.sqrt((w**2).sum())
    ks = {(p, kind): [] for p in rates for kind in ("additive", "corner")}
    for r0 in range(0, reps, 50):  # 50 campaigns at a time: bounded memory
        U = _design_units(design, min(50, reps - r0), n, dim, rng)
        Z = stats.norm.ppf(np.clip(U, 1e-12, 1 - 1e-12))
        S = Z @ w
        for p in rates:
            ks[(p, "additive")].append((S > stats.norm.isf(p)).sum(axis=1))
            c = stats.norm.isf(math.sqrt(p))
            ks[(p, "corner")].append(((Z[:, :, 0] > c) & (Z[:, :, 1] > c)).sum(axis=1))
    out = []
    for (p, kind), parts in ks.items():
        k = np.concatenate(parts)
        up = np.where(k >= n, 1.0, stats.beta.ppf(confidence, k + 1, np.maximum(n - k, 1)))
        cov = float((up >= p).mean())
        out.append(
            dict(
                design=design,
                kind=kind,
                rate=p,
                n=n,
                reps=reps,
                coverage=cov,
                se=math.sqrt(cov * (1 - cov) / reps),
                var_ratio=float(k.var(ddof=1) / (n * p * (1 - p))),
            )
        )
    return out


def coverage_ok(rows: list[dict], confidence: float = 0.95, z: float = 3.0) -> bool:
    """Whether no simulated coverage is below ``confidence`` by more than ``z`` standard errors.

    Parameters
    ----------
    rows : list of dict
        What :func:`cp_coverage` returned.
    confidence : float
        The nominal coverage.
    z : float
        Standard errors allowed below it.

    Returns
    -------
    bool
        True when every row's coverage is within z standard errors of ``confidence`` or above.
    """
    return all(
        r["coverage"] >= confidence - z * max(r["se"], math.sqrt(confidence * (1 - confidence) / r["reps"]))
        for r in rows
    )


class Convergence:
    """Overall failure rate with its Clopper-Pearson bounds and each graded criterion's limit-side percentile
    margin over the first N runs (run_id order), N on a geometric grid."""

    def __init__(
        self,
        fail,
        margins: dict,
        *,
        allowed: float,
        confidence: float,
        pct_lo=0.1,
        pct_hi=99.9,
        sides: dict | None = None,
        points: int = 24,
    ):
        fail = np.asarray(fail, bool)
        n = fail.size
        self.allowed, self.confidence, self.pct_lo, self.pct_hi = allowed, confidence, pct_lo, pct_hi
        grid = np.unique(np.geomspace(min(20, n), n, points).astype(int)) if n >= 2 else np.array([n])
        self.n = grid
        ks = np.cumsum(fail)[grid - 1]
        self.rate = ks / grid
        self.upper = np.array([cp_upper(int(k), int(m), confidence) for k, m in zip(ks, grid)])
        self.lower = np.array([cp_lower(int(k), int(m), confidence) for k, m in zip(ks, grid)])
        self.margins = {}
        for name, m in margins.items():
            m = np.asarray(m, float)
            vals = []
            for g in grid:
                x = m[:g]
                x = x[np.isfinite(x)]
                vals.append(np.percentile(x, pct_lo) if x.size else np.nan)
            self.margins[name] = np.asarray(vals)
