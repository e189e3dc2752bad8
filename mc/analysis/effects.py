"""Effect sizes and the regime prediction: the change of an output per +1 sigma of each input (least squares
on all inputs at once, with t intervals), and how well the inputs predict the stick-slip regime (AUC per
input and cross-validated AUC of a linear score).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from mc.outputs import input_label

from .dataset_reader import Campaign, open_campaign


__all__ = ["DEFAULT_OUTPUTS", "Effects", "effect_sizes", "RegimePrediction", "regime_prediction"]


DEFAULT_OUTPUTS = ("omega_final", "alpha_max_deg", "side_spread", "tension_min_after_deploy_N")


@dataclass
class Effects:
    """Least-squares effects of the inputs on one output: the change of the output per +1 sigma of each
    input (sigma: the input's sample standard deviation over the runs used, i.e. the dispersion's sigma for
    a normal, width / sqrt(12) for a uniform), all inputs fitted at once, with t intervals."""

    output: str
    unit: str
    n: int
    r2: float
    confidence: float
    table: pd.DataFrame  # input, sigma, effect, lo, hi (sorted by |effect|)


def effect_sizes(campaign, outputs=None, *, confidence: float = 0.95) -> dict:
    """Least-squares effect of each input on each output, per +1 sigma of the input.

    Ordinary least squares of each output on the standardised inputs (numpy.linalg.lstsq; intervals
    from the residual variance and scipy.stats.t), completed runs with finite values only.

    Parameters
    ----------
    campaign : Campaign, str or Path
        The campaign (or its folder).
    outputs : sequence of str, optional
        Summary columns (default :data:`DEFAULT_OUTPUTS`).
    confidence : float
        Level of the t intervals (0..1).

    Returns
    -------
    dict
        Output -> :class:`Effects`, or None where too few runs (< inputs + 5) or a constant output.
    """
    from mc.outputs import unit_of

    camp = campaign if isinstance(campaign, Campaign) else open_campaign(campaign)
    df = camp.summary
    ok = camp.ok
    inputs = _varying_inputs(camp)
    out = {}
    X_all = df[inputs].to_numpy(float) if inputs else np.zeros((len(df), 0))
    for o in outputs or DEFAULT_OUTPUTS:
        if o not in df or not inputs:
            continue
        y = pd.to_numeric(df[o], errors="coerce").to_numpy(float)
        m = ok & np.isfinite(y) & np.isfinite(X_all).all(axis=1)
        n, D = int(m.sum()), len(inputs)
        if n < D + 5 or np.ptp(y[m]) == 0:
            out[o] = None
            continue
        X = X_all[m]
        sd = X.std(axis=0, ddof=1)
        Z = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
        A = np.column_stack([np.ones(n), Z])
        beta, *_ = np.linalg.lstsq(A, y[m], rcond=None)
        resid = y[m] - A @ beta
        dof = n - D - 1
        s2 = float(resid @ resid) / dof
        cov = s2 * np.linalg.pinv(A.T @ A)
        se = np.sqrt(np.clip(np.diag(cov)[1:], 0, None))
        tq = float(stats.t.ppf(0.5 + confidence / 2.0, dof))
        tss = float(((y[m] - y[m].mean()) ** 2).sum())
        t = pd.DataFrame(
            {"input": inputs, "sigma": sd, "effect": beta[1:], "lo": beta[1:] - tq * se, "hi": beta[1:] + tq * se}
        )
        t = t.reindex(t["effect"].abs().sort_values(ascending=False).index).reset_index(drop=True)
        out[o] = Effects(
            output=o,
            unit=unit_of(o),
            n=n,
            r2=1.0 - float(resid @ resid) / tss if tss > 0 else 0.0,
            confidence=confidence,
            table=t,
        )
    return out


@dataclass
class RegimePrediction:
    """How well the inputs predict a binary regime (stick-slip): per input the AUC of the Mann-Whitney U
    statistic (0.5: no information, 1 or 0: perfect separation), and the cross-validated AUC of a linear
    score fitted on all inputs (least squares on the 0/1 regime, 5 folds, scored on the held-out runs)."""

    n: int
    share: float
    table: pd.DataFrame  # input, auc, p
    cv_auc: float
    verdict: str  # one honest sentence


def _auc(score, label) -> float:
    pos, neg = score[label], score[~label]
    if pos.size == 0 or neg.size == 0:
        return float("nan")
    return float(stats.mannwhitneyu(pos, neg).statistic / (pos.size * neg.size))


def regime_prediction(
    campaign, regime_column: str = "slack_events_total", *, seed: int = 0, folds: int = 5
) -> RegimePrediction | None:
    """How well the dispersed inputs predict a binary regime (default: any slack event, stick-slip).

    Parameters
    ----------
    campaign : Campaign, str or Path
        The campaign (or its folder).
    regime_column : str
        Summary column whose value > 0 marks the regime.
    seed : int
        Seed of the cross-validation folds.
    folds : int
        Folds of the cross-validated AUC of a linear score on all inputs.

    Returns
    -------
    RegimePrediction or None
        The AUC per input, the cross-validated AUC and one sentence; None with fewer than 20 completed runs,
        no varying input, or one regime only.
    """
    camp = campaign if isinstance(campaign, Campaign) else open_campaign(campaign)
    df = camp.summary[camp.ok]
    inputs = _varying_inputs(camp)
    if regime_column not in df or not inputs:
        return None
    reg = pd.to_numeric(df[regime_column], errors="coerce").fillna(0).to_numpy() > 0
    X = df[inputs].to_numpy(float)
    m = np.isfinite(X).all(axis=1)
    X, reg = X[m], reg[m]
    n = len(reg)
    if n < 20 or reg.all() or not reg.any():
        return None
    rows = []
    for j, c in enumerate(inputs):
        auc = _auc(X[:, j], reg)
        rows.append(dict(input=c, auc=auc, p=float(stats.mannwhitneyu(X[reg, j], X[~reg, j]).pvalue)))
    t = pd.DataFrame(rows)
    t = t.reindex((t["auc"] - 0.5).abs().sort_values(ascending=False).index).reset_index(drop=True)
    Z = (X - X.mean(axis=0)) / np.where(X.std(axis=0) > 0, X.std(axis=0), 1.0)
    A = np.column_stack([np.ones(n), Z])
    fold = np.random.default_rng(seed).permutation(n) % folds
    score = np.empty(n)
    for f in range(folds):
        tr = fold != f
        beta, *_ = np.linalg.lstsq(A[tr], reg[tr].astype(float), rcond=None)
        score[~tr] = A[~tr] @ beta
    cv = _auc(score, reg)
    best = t.loc[0]
    strength = max(cv - 0.5, 0.0)  # below 0.5 out of sample: the fit does not carry over, no prediction
    how = "barely predict it" if strength < 0.1 else "predict it weakly" if strength < 0.25 else "predict it"
    verdict = (
        f"The dispersed inputs {how}: a linear score on all {len(inputs)} inputs separates the regime with a "
        f"cross-validated AUC of {cv:.2f} (0.5 = coin toss, 1 = perfect); the best single input, "
        f"{input_label(best['input'])}, has AUC {best['auc']:.2f}."
    )
    return RegimePrediction(n=n, share=float(reg.mean()), table=t, cv_auc=cv, verdict=verdict)


def _varying_inputs(camp: Campaign) -> list[str]:
    df, ok = camp.summary, camp.ok
    keep = []
    for c in camp.input_columns:
        v = pd.to_numeric(df[c], errors="coerce").to_numpy(float)[ok]
        v = v[np.isfinite(v)]
        if v.size > 1 and np.ptp(v) > 0:
            keep.append(c)
    return keep
