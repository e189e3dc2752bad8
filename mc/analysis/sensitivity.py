"""Sensitivity of key outputs to the sampled inputs (``mc sensitivity``).

* Spearman rank correlation and PRCC (partial rank correlation: correlation of the ranks of
  input j and output after removing the linear effect of the ranks of all other inputs,
  computed from the inverse of the rank-correlation matrix) with percentile-bootstrap
  confidence intervals.  Constant inputs are dropped.  Only completed runs with a finite
  output are used (the failure rate itself is judged by ``mc check``).
* Variance-based Sobol first-order and total indices through ``SALib.analyze.sobol`` when
  the campaign was sampled with a Saltelli design (manifest design == "saltelli"); the rows
  in run_id order are the Saltelli sample.
"""
from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from mc.errors import DatasetError, InputError

from .dataset import Campaign, load_campaign

__all__ = ["DEFAULT_OUTPUTS", "SensitivityResult", "sensitivity", "rank_correlations", "prcc",
           "sobol_indices", "format_sensitivity"]

DEFAULT_OUTPUTS = ("omega_final", "alpha_max_deg", "side_spread", "tension_min_after_deploy_N")
_RERANK_MAX_N = 20000  # above: bootstrap reuses the sample's ranks (see _bootstrap)


def _ranks(a: np.ndarray) -> np.ndarray:
    return stats.rankdata(a, axis=0, method="average")


def _corr_with_last(R: np.ndarray) -> np.ndarray:
    """Pearson correlation of each of the first D columns with the last one."""
    Z = R - R.mean(axis=0)
    sd = np.sqrt((Z ** 2).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return (Z[:, :-1] * Z[:, -1:]).sum(axis=0) / (sd[:-1] * sd[-1])


def _prcc_from_ranks(R: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        C = np.corrcoef(R, rowvar=False)
    C = np.nan_to_num(C, nan=0.0)
    np.fill_diagonal(C, 1.0)
    try:
        P = np.linalg.inv(C)
    except np.linalg.LinAlgError:
        P = np.linalg.pinv(C)
    d = np.diag(P)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = -P[:-1, -1] / np.sqrt(d[:-1] * d[-1])
    return np.clip(r, -1.0, 1.0)


def rank_correlations(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Spearman rho of each column of X with y."""
    return _corr_with_last(_ranks(np.column_stack([X, y])))


def prcc(X: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Partial rank correlation coefficient of each column of X with y."""
    return _prcc_from_ranks(_ranks(np.column_stack([X, y])))


def _bootstrap(X, y, n_boot, confidence, rng):
    n = len(y)
    A = np.column_stack([X, y])
    R0 = _ranks(A)
    sp0, pr0 = _corr_with_last(R0), _prcc_from_ranks(R0)
    sps, prs = [], []
    for _ in range(n_boot):
        idx = rng.integers(0, n, n)
        # Large n: ranks of the resample are a monotone, near-linear transform of the sample's
        # ranks; reusing them saves the re-ranking (difference O(1/sqrt(n)), far below the CI width).
        R = _ranks(A[idx]) if n <= _RERANK_MAX_N else R0[idx]
        sps.append(_corr_with_last(R))
        prs.append(_prcc_from_ranks(R))
    a = (1.0 - confidence) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        sp_lo, sp_hi = np.nanquantile(np.array(sps), [a, 1 - a], axis=0)
        pr_lo, pr_hi = np.nanquantile(np.array(prs), [a, 1 - a], axis=0)
    return sp0, sp_lo, sp_hi, pr0, pr_lo, pr_hi


def _saltelli_problem(campaign: Campaign, kept: list[str]):
    """(problem, second_order, how): the SALib problem the campaign sampled, as its manifest records it
    (``saltelli_problem``: unit columns and factor groups; ``second_order``)."""
    m = campaign.manifest
    if not m.get("saltelli_problem"):
        raise DatasetError(f"{campaign.path}: manifest: saltelli_problem missing for a saltelli design")
    return dict(m["saltelli_problem"]), bool(m["second_order"]), "problem from the manifest"


def sobol_indices(campaign: Campaign, output: str, inputs: list[str], *, seed: int = 0,
                  num_resamples: int = 200, confidence: float = 0.95):
    """SALib Sobol S1/ST for a Saltelli campaign: (DataFrame | None, note)."""
    from SALib.analyze import sobol as sobol_analyze
    df = campaign.summary
    problem, hint, how = _saltelli_problem(campaign, inputs)
    groups = problem.get("groups")
    factors = list(dict.fromkeys(groups)) if groups else list(problem["names"])
    D, n = len(factors), len(df)
    if D == 0:
        return None, "no varying inputs"
    y = pd.to_numeric(df[output], errors="coerce").to_numpy(float)
    bad = int((~np.isfinite(y) | ~campaign.ok).sum())
    if bad:
        return None, (f"Sobol indices of {output} not computed: {bad} failed/non-finite runs break "
                      "the Saltelli sample structure")
    fits2, fits1 = n % (2 * D + 2) == 0, n % (D + 2) == 0
    if hint is not None and (fits2 if hint else fits1):
        second = hint
    elif hint is None and fits1 and fits2:
        return None, (f"Sobol indices not computed: n={n} fits both N(2D+2) and N(D+2) for {D} factors and "
                      "the manifest does not say second_order")
    elif hint is None and (fits1 or fits2):
        second = fits2
    else:
        return None, (f"Sobol indices not computed: n={n} is not a Saltelli sample size for {D} factors "
                      f"({how}; N(2D+2) or N(D+2))")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        Si = sobol_analyze.analyze(problem, y, calc_second_order=second, num_resamples=num_resamples,
                                   conf_level=confidence, print_to_console=False, seed=seed)
    tab = pd.DataFrame({"input": factors, "S1": Si["S1"], "S1_conf": Si["S1_conf"],
                        "ST": Si["ST"], "ST_conf": Si["ST_conf"]})
    base = n // (2 * D + 2 if second else D + 2)
    return tab, f"SALib Sobol, {how}, N={base} base samples, second order={'yes' if second else 'no'}"


@dataclass
class SensitivityResult:
    campaign: str
    inputs: list[str]
    dropped_constant: list[str]
    outputs: list[str]
    tables: dict                 # output -> DataFrame (input, spearman, lo, hi, prcc, lo, hi)
    n_used: dict                 # output -> runs used
    confidence: float
    n_boot: int
    sobol: dict = field(default_factory=dict)   # output -> DataFrame
    notes: list[str] = field(default_factory=list)

    def ranking(self, output: str, by: str = "spearman") -> list[str]:
        t = self.tables.get(output)
        if t is None:
            return []
        return list(t.reindex(t[by].abs().sort_values(ascending=False).index)["input"])

    def to_dict(self) -> dict:
        return dict(campaign=self.campaign, inputs=self.inputs, dropped_constant=self.dropped_constant,
                    outputs=self.outputs, n_used=self.n_used, confidence=self.confidence, n_boot=self.n_boot,
                    correlations={o: t.to_dict(orient="records") for o, t in self.tables.items()},
                    sobol={o: t.to_dict(orient="records") for o, t in self.sobol.items()}, notes=self.notes)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, default=float)


def sensitivity(campaign, outputs=None, *, n_boot: int = 200, confidence: float = 0.95, seed: int = 0,
                sobol: bool | None = None) -> SensitivityResult:
    """Rank correlations / PRCC with bootstrap CIs (and Sobol for Saltelli designs).

    ``campaign``: a :class:`Campaign` or a directory.  ``outputs``: default
    omega_final, alpha_max_deg, side_spread, tension_min_after_deploy_N (missing ones are
    skipped with a note).  ``sobol``: None = when design == 'saltelli'.
    """
    camp = campaign if isinstance(campaign, Campaign) else load_campaign(campaign)
    df = camp.summary
    explicit = outputs is not None
    outputs = list(outputs or DEFAULT_OUTPUTS)
    notes = []
    for o in outputs:
        if o not in df:
            if explicit:
                raise InputError(f"{camp.path}: output {o!r} not in the summary "
                                f"(have: {', '.join(camp.output_columns)})")
            notes.append(f"output {o} not in the summary: skipped")
    outputs = [o for o in outputs if o in df]
    ok = camp.ok
    inputs, dropped = [], []
    for c in camp.input_columns:
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(float)[ok]
        v = v[np.isfinite(v)]
        (inputs if v.size > 1 and np.ptp(v) > 0 else dropped).append(c)
    rng = np.random.default_rng(seed)
    tables, n_used = {}, {}
    X_all = df[inputs].to_numpy(float) if inputs else np.zeros((len(df), 0))
    for o in outputs:
        y = pd.to_numeric(df[o], errors="coerce").to_numpy(float)
        m = ok & np.isfinite(y) & np.isfinite(X_all).all(axis=1)
        n_used[o] = int(m.sum())
        if n_used[o] < max(10, len(inputs) + 3) or np.ptp(y[m]) == 0 or not inputs:
            notes.append(f"output {o}: {n_used[o]} usable runs{' (constant)' if n_used[o] and np.ptp(y[m]) == 0 else ''}: "
                         "no correlations")
            continue
        sp, sl, sh, pr, pl, ph = _bootstrap(X_all[m], y[m], n_boot, confidence, rng)
        t = pd.DataFrame({"input": inputs, "spearman": sp, "spearman_lo": sl, "spearman_hi": sh,
                          "prcc": pr, "prcc_lo": pl, "prcc_hi": ph})
        tables[o] = t.reindex(t["spearman"].abs().sort_values(ascending=False).index).reset_index(drop=True)
    sob = {}
    if sobol or (sobol is None and camp.design == "saltelli"):
        for o in outputs:
            tab, note = sobol_indices(camp, o, inputs, seed=seed, confidence=confidence)
            notes.append(f"{o}: {note}")
            if tab is not None:
                sob[o] = tab.reindex(tab["ST"].sort_values(ascending=False).index).reset_index(drop=True)
    return SensitivityResult(campaign=str(camp.path), inputs=inputs, dropped_constant=dropped, outputs=outputs,
                             tables=tables, n_used=n_used, confidence=confidence, n_boot=n_boot, sobol=sob,
                             notes=notes)


def format_sensitivity(res: SensitivityResult, top: int = 10) -> str:
    cl = f"{res.confidence:.0%}"
    out = [f"sensitivity of {res.campaign}: {len(res.inputs)} inputs"
           + (f" (dropped constant: {', '.join(res.dropped_constant)})" if res.dropped_constant else "")
           + f", bootstrap {res.n_boot}x, {cl} CI"]
    for o, t in res.tables.items():
        out.append(f"\n{o}  (n={res.n_used[o]})")
        out.append(f"  {'input':<26}{'spearman':>9}  {cl + ' CI':<17}{'PRCC':>7}  {cl + ' CI':<17}")
        for _, r in t.head(top).iterrows():
            out.append(f"  {r['input']:<26}{r['spearman']:>+9.3f}  [{r['spearman_lo']:+.3f}, {r['spearman_hi']:+.3f}]"
                       f"{r['prcc']:>+8.3f}  [{r['prcc_lo']:+.3f}, {r['prcc_hi']:+.3f}]")
    for o, t in res.sobol.items():
        out.append(f"\nSobol indices of {o}")
        out.append(f"  {'input':<26}{'S1':>8} {'+-':>7}{'ST':>8} {'+-':>7}")
        for _, r in t.head(top).iterrows():
            out.append(f"  {r['input']:<26}{r['S1']:>8.3f} {r['S1_conf']:>7.3f}{r['ST']:>8.3f} {r['ST_conf']:>7.3f}")
    for n in res.notes:
        out.append(f"note: {n}")
    return "\n".join(out)
