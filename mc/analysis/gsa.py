"""Global sensitivity indices that say when they cannot be trusted (the methods behind ``mc sensitivity``).

Arrays in, tables out; no campaign I/O here (that is :mod:`mc.analysis.sensitivity`).

* :func:`sobol_checked` -- SALib's Sobol' S1 / ST of a Saltelli sample with their bootstrap intervals,
  the same estimator on the first half of the design (the convergence check on doubling N), and the
  honesty flags below.
* :func:`variance_concentration` -- the share of the output's total variance carried by the top 1 % of
  the runs (:data:`CONCENTRATION_TOP`).  A normal output gives 0.085, a uniform one 0.030, the
  Ishigami function 0.10, Sobol' G (a = 0, 1, 4.5, 9, 99, 99) 0.088 (10^6 draws each); above :data:`CONCENTRATION_LIMIT` (0.5) a few runs hold most of the variance and
  no variance share estimated from a few thousand runs means anything: the output is bimodal (a rare
  regime) and the variance-based indices are flagged.

Flags of an index (the ``flag`` column, the report and ``--json``):

* ``outside``: the estimate lies outside [0, 1] by more than its interval half-width (an index is a share
  of variance; an estimate that far out is noise, not a share);
* ``unstable``: the estimate on the first half of the design differs from the whole design's by more
  than the half design's interval half-width (not converged on doubling N);
* ``uninformative``: the interval half-width is above 0.5 (the interval is wider than [0, 1] itself);
* ``wide``: the interval half-width is above :data:`TARGET_HALF_WIDTH` (0.1): screening only.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from .defaults import GIVEN_DATA_BOOT

__all__ = [
    "CONCENTRATION_TOP",
    "CONCENTRATION_LIMIT",
    "TARGET_HALF_WIDTH",
    "TOP_INDICES",
    "variance_concentration",
    "sobol_checked",
    "base_samples_for",
    "GIVEN_DATA_BOOT",
    "rank_sobol",
    "pawn_median",
    "given_data_indices",
    "share_text",
    "filtering",
    "failure_drivers",
]

CONCENTRATION_TOP = 0.01
"""The share of the runs whose part of the total variance is measured (the top 1 % by squared deviation)."""
CONCENTRATION_LIMIT = 0.5
"""Above it the top 1 % of the runs carry most of the output's variance: the indices are flagged."""
TARGET_HALF_WIDTH = 0.1
"""An index whose interval half-width is above it is screening only."""
TOP_INDICES = 3
"""The inputs (by ST) whose interval widths decide trusted / screening and the N needed."""


def variance_concentration(y, top: float = CONCENTRATION_TOP) -> float:
    """Share of sum((y - mean)^2) carried by the ceil(top n) runs of largest (y - mean)^2 (nan if the
    output is constant or fewer than 2 values).

    Parameters
    ----------
    y : array_like
        The output values (finite).
    top : float
        The share of the runs counted (default 0.01).

    Returns
    -------
    float
        In (0, 1]; 0.085 for a normal sample, 0.030 for a uniform one, near 1 when a handful of
        runs of another regime own the variance.
    """
    y = np.asarray(y, float)
    y = y[np.isfinite(y)]
    if y.size < 2:
        return math.nan
    d2 = (y - y.mean()) ** 2
    tot = float(d2.sum())
    if tot <= 0:
        return math.nan
    k = max(1, math.ceil(top * y.size))
    return float(np.sort(d2)[-k:].sum() / tot)


def base_samples_for(N: int, half_width: float, target: float = TARGET_HALF_WIDTH) -> int:
    """The base-sample count at which an interval of half-width ``half_width`` shrinks to ``target``.

    Half-widths scale as 1/sqrt(N).

    Parameters
    ----------
    N : int
        The base samples the half-width was measured at.
    half_width : float
        The measured half-width.
    target : float
        The wanted half-width.

    Returns
    -------
    int
        The power of 2 at or above N (half_width / target)^2; N itself when the half-width is within
        target already (or not finite).
    """
    if not math.isfinite(half_width) or half_width <= target:
        return int(N)
    need = N * (half_width / target) ** 2
    return int(2 ** math.ceil(math.log2(need)))


def _analyze(problem, y, second_order, num_resamples, confidence, seed):
    from SALib.analyze import sobol as sobol_analyze

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return sobol_analyze.analyze(
            problem,
            y,
            calc_second_order=second_order,
            num_resamples=num_resamples,
            conf_level=confidence,
            print_to_console=False,
            seed=seed,
        )


def sobol_checked(
    problem: dict,
    y,
    *,
    second_order: bool,
    num_resamples: int = 200,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[pd.DataFrame, dict]:
    """SALib Sobol' indices with their intervals, the half-design check and the honesty flags.

    Parameters
    ----------
    problem : dict
        The SALib problem the Saltelli sample was drawn from (names, bounds, optional groups).
    y : array_like
        The output in the sample's row order (N (2D + 2) or N (D + 2) rows, all finite).
    second_order : bool
        Whether the sample carries the second-order block (N (2D + 2) rows).
    num_resamples, confidence, seed
        SALib's bootstrap resamples, the interval's confidence level and the bootstrap seed.

    Returns
    -------
    (DataFrame, dict)
        The table (input, S1, S1_conf, ST, ST_conf, S1_half, ST_half, flag; sorted by ST, descending;
        ``*_conf`` is SALib's interval half-width) and the check: base (N), concentration, max_half_width
        (of the top :data:`TOP_INDICES` inputs' S1 and ST), n_needed (base samples for
        :data:`TARGET_HALF_WIDTH`; None when flagged: more runs of the same design do not fix a rare regime),
        runs_needed, status ('trusted', 'screening' or 'flagged') and flags (sentences).
    """
    y = np.asarray(y, float)
    groups = problem.get("groups")
    factors = list(dict.fromkeys(groups)) if groups else list(problem["names"])
    D = len(factors)
    step = 2 * D + 2 if second_order else D + 2
    N = y.size // step
    Si = _analyze(problem, y, second_order, num_resamples, confidence, seed)
    tab = pd.DataFrame(
        {"input": factors, "S1": Si["S1"], "S1_conf": Si["S1_conf"], "ST": Si["ST"], "ST_conf": Si["ST_conf"]}
    )
    if N >= 4:
        Sh = _analyze(problem, y[: (N // 2) * step], second_order, num_resamples, confidence, seed)
        tab["S1_half"], tab["ST_half"] = Sh["S1"], Sh["ST"]
        tab["S1_half_conf"], tab["ST_half_conf"] = Sh["S1_conf"], Sh["ST_conf"]
    else:
        for c in ("S1_half", "ST_half", "S1_half_conf", "ST_half_conf"):
            tab[c] = np.nan
    tab = tab.reindex(tab["ST"].sort_values(ascending=False).index).reset_index(drop=True)
    flags_col = []
    for _, r in tab.iterrows():
        f = []
        for k in ("S1", "ST"):
            s, c = r[k], r[f"{k}_conf"]
            if not (np.isfinite(s) and np.isfinite(c)) or s < -c or s > 1 + c:
                f.append(f"{k} outside")
            elif c > 0.5:
                f.append(f"{k} uninformative")
            if np.isfinite(r[f"{k}_half"]) and abs(r[f"{k}_half"] - s) > r[f"{k}_half_conf"]:
                f.append(f"{k} unstable")
        if max(r["S1_conf"], r["ST_conf"]) > TARGET_HALF_WIDTH:
            f.append("wide")
        flags_col.append(", ".join(f))
    tab["flag"] = flags_col
    conc = variance_concentration(y)
    top = tab.head(TOP_INDICES)
    hw = float(np.nanmax(np.r_[top["S1_conf"].to_numpy(float), top["ST_conf"].to_numpy(float)]))
    if not math.isfinite(hw):
        hw = math.inf
    sentences = []
    if math.isfinite(conc) and conc > CONCENTRATION_LIMIT:
        sentences.append(
            f"the top {CONCENTRATION_TOP:.0%} of the runs carry {conc:.0%} of the variance (a rare regime "
            "owns it): variance shares are meaningless here"
        )
    n_out = int(tab["flag"].str.contains("outside").sum())
    if n_out:
        sentences.append(f"{n_out} input(s) with an index outside [0, 1] by more than its interval")
    n_uni = int(tab["flag"].str.contains("uninformative").sum())
    if n_uni:
        sentences.append(f"{n_uni} input(s) with an interval wider than [0, 1] itself")
    n_uns = int(tab["flag"].str.contains("unstable").sum())
    if n_uns:
        sentences.append(f"{n_uns} input(s) whose index moves by more than its interval from N/2 to N")
    if sentences:
        status = "flagged"
    elif hw > TARGET_HALF_WIDTH:
        status = "screening"
        sentences.append(
            f"screening only: interval half-width up to {hw:.2f} on the top indices at N={N} (target "
            f"{TARGET_HALF_WIDTH})"
        )
    else:
        status = "trusted"
    check = dict(
        base=int(N),
        concentration=conc,
        max_half_width=hw,
        n_needed=base_samples_for(N, hw) if status != "flagged" else None,
        runs_needed=base_samples_for(N, hw) * step if status != "flagged" else None,
        status=status,
        flags=sentences,
    )
    return tab, check


PAWN_SLIDES = 10
"""Conditioning intervals of SALib's PAWN (its S)."""


def rank_sobol(X, y, *, confidence: float = 0.95, n_boot: int = GIVEN_DATA_BOOT, seed: int = 0):
    """First-order Sobol' indices from a given sample, with their bootstrap interval.

    OpenTURNS's RankSobolSensitivityAlgorithm (the rank-based estimator of Gamboa, Klein and Lagnoux 2022).

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input (any design, i.i.d. rows).
    y : ndarray, shape (n,)
        The output.
    confidence : float
        Level of the bootstrap interval (0..1).
    n_boot : int
        Bootstrap resamples.
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    (S1, lo, hi) : tuple of ndarray
        One value per column of X.
    """
    import openturns as ot

    X = np.asarray(X, float)
    y = np.asarray(y, float)
    ot.RandomGenerator.SetSeed(int(seed))
    alg = ot.RankSobolSensitivityAlgorithm(ot.Sample(X), ot.Sample(y[:, None]))
    alg.setBootstrapSize(int(n_boot))
    alg.setConfidenceLevel(float(confidence))
    s1 = np.array(alg.getFirstOrderIndices(), float)
    iv = alg.getFirstOrderIndicesInterval()
    return s1, np.array(iv.getLowerBound(), float), np.array(iv.getUpperBound(), float)


def pawn_median(X, y, names, *, seed: int = 0, slides: int = PAWN_SLIDES) -> np.ndarray:
    """SALib's PAWN index of each column of X.

    The median over ``slides`` conditioning intervals of the Kolmogorov-Smirnov distance between the
    output's unconditional and conditional distributions.  Moment-independent: a rare regime with huge
    outputs weighs by its share of runs, not its variance.  SALib gives no interval.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input (any design, i.i.d. rows).
    y : ndarray, shape (n,)
        The output.
    names : list of str
        The inputs' names.
    seed : int
        SALib's seed.
    slides : int
        Conditioning intervals.

    Returns
    -------
    ndarray, shape (d,)
        The index of each input, in [0, 1].
    """
    from SALib.analyze import pawn

    X = np.asarray(X, float)
    problem = {"num_vars": X.shape[1], "names": list(names), "bounds": [[float(a.min()), float(a.max())] for a in X.T]}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return np.asarray(pawn.analyze(problem, X, np.asarray(y, float), S=slides, seed=seed)["median"], float)


def given_data_indices(
    X, y, names, *, confidence: float = 0.95, n_boot: int = GIVEN_DATA_BOOT, seed: int = 0
) -> pd.DataFrame:
    """Rank-Sobol S1 (with interval) and PAWN of every input, from any sample of (X, y) rows.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input (any design, i.i.d. rows).
    y : ndarray, shape (n,)
        The output.
    names : list of str
        The inputs' names.
    confidence : float
        Level of the S1 intervals (0..1).
    n_boot : int
        Bootstrap resamples.
    seed : int
        Seed of the bootstrap and of PAWN.

    Returns
    -------
    DataFrame
        input, S1, S1_lo, S1_hi, pawn, flag; sorted by S1, descending.  ``flag``: 'outside' when the
        interval lies wholly outside [0, 1], 'wide' when its half-width exceeds :data:`TARGET_HALF_WIDTH`.
    """
    s1, lo, hi = rank_sobol(X, y, confidence=confidence, n_boot=n_boot, seed=seed)
    pw = pawn_median(X, y, names, seed=seed)
    t = pd.DataFrame({"input": list(names), "S1": s1, "S1_lo": lo, "S1_hi": hi, "pawn": pw})
    t["flag"] = [
        "outside" if (h < 0 or l_ > 1) else "wide" if (h - l_) / 2 > TARGET_HALF_WIDTH else "" for l_, h in zip(lo, hi)
    ]
    return t.reindex(t["S1"].sort_values(ascending=False).index).reset_index(drop=True)


GIVEN_PARALLEL_MIN = 2_000_000
"""Runs x inputs x tables above which the given-data tables are computed in worker processes (joblib's
loky, one per core up to the number of tables).  OpenTURNS's rank-Sobol bootstrap holds the GIL and its
random generator is global, so threads would neither gain nor give the same intervals; processes give
both (each call seeds the generator itself).  Below it a worker's start (~2 s: numpy, OpenTURNS, SALib)
costs more than it saves."""


def _given_tables(data, inputs, *, confidence, n_boot, seed):
    """:func:`given_data_indices` of each (X, y) in ``data``, in worker processes where that pays."""
    import os

    jobs = min(len(data), os.cpu_count() or 1)
    if jobs < 2 or sum(X.size for X, _ in data) < GIVEN_PARALLEL_MIN:
        return [given_data_indices(X, y, inputs, confidence=confidence, n_boot=n_boot, seed=seed) for X, y in data]
    from joblib import Parallel, delayed

    f = delayed(given_data_indices)
    return Parallel(n_jobs=jobs, backend="loky")(
        f(X, y, inputs, confidence=confidence, n_boot=n_boot, seed=seed) for X, y in data
    )


FILTER_BOOT = 200
"""Bootstrap resamples of the Monte Carlo filtering distances."""
TAIL_SHARE = 0.1
"""A margin's near-failure event: the runs in its lowest 10 %."""
MIN_EVENTS = 5
"""Fewer runs in an event (or out of it): no ranking, one line saying so."""


def share_text(k: int, n: int) -> str:
    """k of n in percent without rounding a rare event to nothing: 18 of 5000 is '0.36 %', not '0 %'.

    Parameters
    ----------
    k : int
        The count.
    n : int
        Of how many.

    Returns
    -------
    str
        The share, e.g. '36 %', '0.36 %'.
    """
    x = 100.0 * k / max(n, 1)
    return f"{x:.0f} %" if x >= 10 or x == 0 else f"{x:.2g} %"


def _ks_weighted(xs_order, ev_sorted, w, k, m):
    """KS distances of B resamples at once: w (B, n) resample counts in the sorted order of one input,
    ev_sorted the event flags in that order; k, m the event / non-event sizes of each resample."""
    cf = np.cumsum(w * ev_sorted, axis=1) / k
    cp = np.cumsum(w * ~ev_sorted, axis=1) / m
    return np.abs(cf - cp).max(axis=1)


def filtering(
    X, event, names, *, n_boot: int = FILTER_BOOT, confidence: float = 0.95, seed: int = 0, boot_top: int = 10
) -> pd.DataFrame:
    """Monte Carlo filtering (regional sensitivity analysis) of a binary event.

    Per input the two-sample Kolmogorov-Smirnov distance between its distribution in the event's runs and
    in the others, its p-value (scipy.stats.ks_2samp: exact for small samples) and a stratified
    percentile-bootstrap interval (the event's and the other runs resampled separately, so every resample
    holds the same counts) for the ``boot_top`` inputs of largest distance (the others' interval: nan).

    The partition is that of SALib's ``rsa`` (behavioural / non-behavioural runs); SALib scores it with a
    Cramer-von Mises statistic per output-quantile bin, without a p-value or an interval, and drops a bin
    whose outputs are all equal (a 0/1 event), hence scipy's test here.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input.
    event : ndarray of bool, shape (n,)
        The runs in the event.
    names : list of str
        The inputs' names.
    n_boot : int
        Bootstrap resamples.
    confidence : float
        Level of the intervals (0..1).
    seed : int
        Seed of the bootstrap.
    boot_top : int
        Inputs that get an interval.

    Returns
    -------
    DataFrame
        input, ks, ks_lo, ks_hi, p, significant (p below 0.05 / the number of inputs: Bonferroni),
        n_event, n; sorted by ks, descending.  Empty when fewer than :data:`MIN_EVENTS` runs are in the
        event or out of it.
    """
    from scipy import stats

    X = np.asarray(X, float)
    ev = np.asarray(event, bool)
    n, D = X.shape
    k = int(ev.sum())
    cols = ["input", "ks", "ks_lo", "ks_hi", "p", "significant", "n_event", "n"]
    if k < MIN_EVENTS or n - k < MIN_EVENTS:
        return pd.DataFrame(columns=cols)
    rng = np.random.default_rng(seed)
    idx_e, idx_o = np.flatnonzero(ev), np.flatnonzero(~ev)
    W = np.zeros((n_boot, n))
    W[:, idx_e] = rng.multinomial(k, np.full(k, 1.0 / k), size=n_boot)
    W[:, idx_o] = rng.multinomial(n - k, np.full(n - k, 1.0 / (n - k)), size=n_boot)
    a = (1.0 - confidence) / 2.0
    rows = []
    for j in range(D):
        r = stats.ks_2samp(X[ev, j], X[~ev, j])
        rows.append(dict(input=names[j], ks=float(r.statistic), ks_lo=math.nan, ks_hi=math.nan, p=float(r.pvalue)))
    t = pd.DataFrame(rows)
    for j in np.argsort(-t["ks"].to_numpy(), kind="stable")[:boot_top] if n_boot else []:
        order = np.argsort(X[:, j], kind="stable")
        d = _ks_weighted(order, ev[order], W[:, order], k, n - k)
        t.loc[j, ["ks_lo", "ks_hi"]] = np.quantile(d, [a, 1 - a])
    t["significant"] = t["p"] < 0.05 / D
    t["n_event"], t["n"] = k, n
    return t.reindex(t["ks"].sort_values(ascending=False).index).reset_index(drop=True)[cols]


def failure_drivers(
    X,
    names,
    events: dict,
    margins: dict | None = None,
    *,
    n_boot: int = FILTER_BOOT,
    confidence: float = 0.95,
    seed: int = 0,
) -> dict:
    """What drives the failures: :func:`filtering` of each failure event and of each margin's near-failure tail.

    The tail of a continuous margin (the runs in its lowest :data:`TAIL_SHARE`) exists even where no run
    fails.

    Parameters
    ----------
    X : ndarray, shape (n, d)
        The inputs, one column per input.
    names : list of str
        The inputs' names.
    events : dict
        Name -> bool per run: the overall failure and each criterion's.
    margins : dict, optional
        Name -> signed margin per run (negative = failing).
    n_boot : int
        Bootstrap resamples.
    confidence : float
        Level of the intervals (0..1).
    seed : int
        Seed of the bootstrap.

    Returns
    -------
    dict
        name -> {"target": what was filtered (words), "kind": 'failure' or 'margin tail', "n_event",
        "n", "table": DataFrame (see :func:`filtering`) or None, "note"}.
    """
    X = np.asarray(X, float)
    n = X.shape[0]
    out = {}
    for name, ev in events.items():
        ev = np.asarray(ev, bool)
        k = int(ev.sum())
        t = filtering(X, ev, names, n_boot=n_boot, confidence=confidence, seed=seed)
        out[name] = dict(
            target=f"{name}: failing runs ({k} of {n}, {share_text(k, n)})",
            kind="failure",
            n_event=k,
            n=n,
            table=t if len(t) else None,
            note="" if len(t) else f"{k} failing run(s): fewer than {MIN_EVENTS}, no ranking",
        )
    for name, m in (margins or {}).items():
        m = np.asarray(m, float)
        ok = np.isfinite(m)
        if ok.sum() < 2 * MIN_EVENTS / TAIL_SHARE:
            continue
        q = float(np.quantile(m[ok], TAIL_SHARE))
        ev = ok & (m <= q)
        t = filtering(X[ok], ev[ok], names, n_boot=n_boot, confidence=confidence, seed=seed)
        out[f"{name} (margin)"] = dict(
            target=f"{name}: the lowest {TAIL_SHARE:.0%} of its margin (margin <= {q:+.3g}; {int(ev.sum())} runs)",
            kind="margin tail",
            n_event=int(ev.sum()),
            n=int(ok.sum()),
            table=t if len(t) else None,
            note="",
        )
    return out
